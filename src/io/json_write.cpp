#include "io/json_write.hpp"

#include <charconv>
#include <cmath>

namespace pickcell::io::json_write {
namespace {

bool isContainer(const Document& v) {
  return v.is_array() || v.is_object();
}

bool onlyScalars(const Document& list) {
  for (const auto& item : list) {
    if (isContainer(item)) return false;
  }
  return true;
}

void newLine(std::string& out, int indent) {
  out += '\n';
  out.append(static_cast<std::size_t>(indent), ' ');
}

void writeValue(const Document& v, int indent, std::string& out);

void writeList(const Document& list, int indent, std::string& out) {
  // Lists of scalars stay on one line: matrices read better that way.
  const bool one_line = onlyScalars(list);
  out += '[';
  bool first = true;
  for (const auto& item : list) {
    if (!first) out += one_line ? ", " : ",";
    if (!one_line) newLine(out, indent + 2);
    first = false;
    writeValue(item, indent + 2, out);
  }
  if (!one_line) newLine(out, indent);
  out += ']';
}

void writeMap(const Document& map, int indent, std::string& out) {
  out += '{';
  bool first = true;
  for (const auto& [key, child] : map.items()) {
    if (!first) out += ',';
    first = false;
    newLine(out, indent + 2);
    out += quoted(key) + ": ";
    writeValue(child, indent + 2, out);
  }
  newLine(out, indent);
  out += '}';
}

void writeValue(const Document& v, int indent, std::string& out) {
  if (isContainer(v) && v.empty()) {
    out += v.is_array() ? "[]" : "{}";
  } else if (v.is_array()) {
    writeList(v, indent, out);
  } else if (v.is_object()) {
    writeMap(v, indent, out);
  } else {
    out += scalarText(v);
  }
}

}  // namespace

std::string toJson(const Document& document) {
  std::string out;
  writeValue(document, 0, out);
  return out + "\n";
}

std::string numberText(double value) {
  if (!std::isfinite(value)) return "null";
  if (value == 0) return "0";  // also turns -0 into 0
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

std::string quoted(const std::string& text) {
  return Document(text).dump(-1, ' ', false, Document::error_handler_t::replace);
}

std::string scalarText(const Document& value) {
  switch (value.type()) {
    case Document::value_t::number_float:
      return numberText(value.get<double>());
    case Document::value_t::string:
      return quoted(value.get_ref<const std::string&>());
    case Document::value_t::array:
    case Document::value_t::object:
      return "";
    default:  // null, booleans, integers: nlohmann writes them as JSON does
      return value.dump();
  }
}

}  // namespace pickcell::io::json_write
