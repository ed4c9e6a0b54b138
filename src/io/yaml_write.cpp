#include "io/yaml_write.hpp"

namespace pickcell::io::yaml_write {
namespace {

using json_write::scalarText;

bool isContainer(const Document& v) {
  return v.is_array() || v.is_object();
}

void indentTo(std::string& out, int indent) {
  out.append(static_cast<std::size_t>(indent), ' ');
}

// One-line flow form: {key: value, ...} / [a, b].
void writeFlow(const Document& v, std::string& out) {
  if (v.is_array()) {
    out += "[";
    bool first = true;
    for (const auto& item : v) {
      if (!first) out += ", ";
      first = false;
      writeFlow(item, out);
    }
    out += "]";
  } else if (v.is_object()) {
    out += "{";
    bool first = true;
    for (const auto& [key, child] : v.items()) {
      if (!first) out += ", ";
      first = false;
      out += key + ": ";
      writeFlow(child, out);
    }
    out += "}";
  } else {
    out += scalarText(v);
  }
}

// Whether `v`, `depth` levels below the document (0: the document), goes on one line.
bool oneLine(const Document& v, int depth, int block_levels) {
  if (!isContainer(v) || v.empty() || depth >= block_levels) return true;
  if (v.is_object()) return false;
  for (const auto& item : v) {
    if (isContainer(item)) return false;
  }
  return true;  // a list of scalars
}

struct Writer {
  int block_levels;
  std::string out;

  void block(const Document& v, int depth, int indent);
  void map(const Document& v, int depth, int indent, bool first_line_indented);
};

void Writer::map(const Document& v, int depth, int indent, bool first_line_indented) {
  bool first = true;
  for (const auto& [key, child] : v.items()) {
    if (!first || first_line_indented) indentTo(out, indent);
    first = false;
    out += key + ":";
    if (oneLine(child, depth + 1, block_levels)) {
      out += " ";
      writeFlow(child, out);
      out += "\n";
    } else {
      out += "\n";
      block(child, depth + 1, indent + 2);
    }
  }
}

void Writer::block(const Document& v, int depth, int indent) {
  if (v.is_object()) {
    map(v, depth, indent, true);
    return;
  }
  for (const auto& item : v) {
    indentTo(out, indent);
    out += "- ";
    if (oneLine(item, depth + 1, block_levels)) {
      writeFlow(item, out);
      out += "\n";
    } else if (item.is_object()) {
      map(item, depth + 1, indent + 2, false);
    } else {
      out += "\n";
      block(item, depth + 1, indent + 2);
    }
  }
}

}  // namespace

std::string toYaml(const Document& document, int block_levels) {
  Writer writer{block_levels, {}};
  if (oneLine(document, 0, block_levels)) {
    writeFlow(document, writer.out);
    return writer.out + "\n";
  }
  writer.block(document, 0, 0);
  return writer.out;
}

}  // namespace pickcell::io::yaml_write
