// Every pointer from the code to a README section (an error message, a usage text or a comment in
// src/ or drivers/: `README "Section"`, `README 'Section'`, `README, "Section"`,
// `README.md, "Section"`, `README: "Section"`, also broken over comment lines or string
// literals) must name a heading of README.md that exists: the heading itself, or its part before
// ": " ("Synthetic cell" for "Synthetic cell: pickcell-synth").
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;

struct Reference {
  std::string section;
  int line = 0;
};

std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

bool isSpace(char c) {
  return c == ' ' || c == '\t';
}

// After a line break inside a quoted section name: skips the indentation and the comment marker
// of the next line ("//", "///", "#", "*"). Returns the position of the next character.
std::size_t skipContinuation(const std::string& text, std::size_t at) {
  while (at < text.size() && isSpace(text[at])) ++at;
  while (at < text.size() && (text[at] == '/' || text[at] == '#' || text[at] == '*')) ++at;
  while (at < text.size() && isSpace(text[at])) ++at;
  return at;
}

// The quoted section name starting at text[at] (a quote, maybe escaped as in a C++ string
// literal); empty when there is none. A name may run over a line break of a comment.
std::string quotedName(const std::string& text, std::size_t at) {
  const bool escaped = at < text.size() && text[at] == '\\';
  if (escaped) ++at;
  if (at >= text.size() || (text[at] != '"' && text[at] != '\'')) return "";
  const char quote = text[at++];
  std::string name;
  while (at < text.size() && name.size() < 100) {
    const char c = text[at];
    if (c == '\n') {
      name += ' ';
      at = skipContinuation(text, at + 1);
      continue;
    }
    if (escaped && c == '\\' && at + 1 < text.size() && text[at + 1] == quote) return name;
    if (!escaped && c == quote) return name;
    if (escaped && c == '"') {  // the C++ literal goes on in the next one: "... a "  "b ..."
      const std::size_t next = text.find_first_not_of(" \t\n", at + 1);
      if (next != std::string::npos && text[next] == '"') {
        at = next + 1;
        continue;
      }
    }
    name += c;
    ++at;
  }
  return "(unterminated: " + name + ")";
}

// Every README reference of `text` with its line.
std::vector<Reference> referencesIn(const std::string& text) {
  std::vector<Reference> found;
  for (std::size_t at = text.find("README"); at != std::string::npos;
       at = text.find("README", at + 1)) {
    std::size_t p = at + 6;
    if (text.compare(p, 3, ".md") == 0) p += 3;
    if (p < text.size() && (text[p] == ',' || text[p] == ':')) ++p;
    while (p < text.size() && isSpace(text[p])) ++p;
    if (p == at + 6 && text[p] == '\'') continue;  // README's
    const std::string name = quotedName(text, p);
    if (name.empty()) continue;
    const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
    found.push_back({name, line});
  }
  return found;
}

// The headings of a Markdown text ("#" to "######" outside ``` blocks), without the marks.
std::vector<std::string> headingsOf(const std::string& markdown) {
  std::vector<std::string> headings;
  std::istringstream lines(markdown);
  bool in_code = false;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("```", 0) == 0) in_code = !in_code;
    if (in_code || line.empty() || line[0] != '#') continue;
    const std::size_t text = line.find_first_not_of('#');
    if (text == std::string::npos || text > 6 || line[text] != ' ') continue;
    std::string heading = line.substr(text + 1);
    while (!heading.empty() && isSpace(heading.back())) heading.pop_back();
    headings.push_back(heading);
  }
  return headings;
}

bool namesAHeading(const std::string& section, const std::vector<std::string>& headings) {
  return std::any_of(headings.begin(), headings.end(), [&](const std::string& h) {
    const std::size_t colon = h.find(": ");
    return h == section || (colon != std::string::npos && h.substr(0, colon) == section);
  });
}

std::vector<std::string> sectionsOf(const std::vector<Reference>& references) {
  std::vector<std::string> sections;
  for (const Reference& r : references) sections.push_back(r.section);
  return sections;
}

TEST(ReadmeReferences, TheScannerReadsTheFormsUsedInTheCode) {
  const std::string code =
      "// see README \"Alpha\" and README 'Beta'\n"
      "# (README, \"Gamma\") and (README: \"Delta\")\n"
      "  throw X(\"see README.md, \\\"Epsilon\\\"\");\n"
      "  /// coarse to fine (README \"Targets and\n"
      "  /// detection\").\n"
      "# folders (README, \"Zeta\n"
      "# eta\"); the README says nothing here; README.md is the manual\n"
      "  R\"(--config FILE  see README.md, \"Configuration\")\"\n"
      "  \"20 to 200 (README, \\\"Calibrating a \"\n"
      "     \"cell\\\")\");\n"
      "// the README's sections\n";
  EXPECT_EQ(sectionsOf(referencesIn(code)),
            (std::vector<std::string>{"Alpha", "Beta", "Gamma", "Delta", "Epsilon",
                                      "Targets and detection", "Zeta eta", "Configuration",
                                      "Calibrating a cell"}));
  EXPECT_EQ(referencesIn(code)[5].line, 4);

  const std::string markdown =
      "# pickcell\n\n```sh\n# 1. not a heading\n```\n## The dataset\n### Is it honest?\n"
      "## Synthetic cell: pickcell-synth\n#hashtag\n";
  const std::vector<std::string> headings = headingsOf(markdown);
  EXPECT_EQ(headings, (std::vector<std::string>{"pickcell", "The dataset", "Is it honest?",
                                                "Synthetic cell: pickcell-synth"}));
  EXPECT_TRUE(namesAHeading("The dataset", headings));
  EXPECT_TRUE(namesAHeading("Synthetic cell", headings));
  EXPECT_TRUE(namesAHeading("Synthetic cell: pickcell-synth", headings));
  EXPECT_FALSE(namesAHeading("Dataset format", headings));
  EXPECT_FALSE(namesAHeading("1. not a heading", headings));
  EXPECT_FALSE(namesAHeading("Synthetic", headings));
}

TEST(ReadmeReferences, EveryReferenceInSrcAndDriversNamesAReadmeHeading) {
  const fs::path root = PICKCELL_SOURCE_DIR;
  const std::vector<std::string> headings = headingsOf(readText(root / "README.md"));
  ASSERT_GT(headings.size(), 20u);
  int checked = 0;
  std::string problems;
  for (const char* folder : {"src", "drivers"}) {
    for (const auto& entry : fs::recursive_directory_iterator(root / folder)) {
      if (!entry.is_regular_file()) continue;
      for (const Reference& r : referencesIn(readText(entry.path()))) {
        ++checked;
        if (namesAHeading(r.section, headings)) continue;
        problems += "  " + fs::relative(entry.path(), root).string() + ":" +
                    std::to_string(r.line) + ": README \"" + r.section + "\"\n";
      }
    }
  }
  // The code points at the manual in about a dozen places; none found means a broken scanner.
  EXPECT_GE(checked, 8);
  EXPECT_EQ(problems, "") << "README references to sections that do not exist:\n" << problems;
}

}  // namespace
}  // namespace pickcell::cli
