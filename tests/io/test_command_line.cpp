// The one command-line parser of every program: options and values, the usage errors and their
// messages, --help/--version, and the help layout that help2man reads.
#include "io/command_line.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

namespace pickcell::io {
namespace {

CommandSpec toolSpec() {
  return {"tool sub",
          {"DATASET [OPTION]...", "--list"},
          "Does a thing to DATASET.\n",
          {},
          {{"out", "FILE", "where the result goes"},
           {"count", "N", "how many"},
           {"json", "", "print JSON"},
           {"a-very-long-option-name-here", "VALUE",
            "a long option whose help goes on the next line, and which is long enough to be "
            "wrapped onto a further line at the same column"}},
          "A note after the options.\n",
          {{"0", "fine"}, {"2", "usage error"}}};
}

std::string usageMessage(const std::vector<std::string>& args) {
  try {
    parseArgs(toolSpec(), args);
  } catch (const UsageError& e) {
    EXPECT_EQ(e.command(), "tool sub");
    return e.what();
  }
  ADD_FAILURE() << "no usage error";
  return "";
}

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(CommandLine, ReadsOptionsValuesAndPositionals) {
  const ParsedArgs p = parseArgs(
      toolSpec(), {"set", "--out", "a.yaml", "--count=3", "--json", "--", "--not-an-option"});
  EXPECT_EQ(p.command, "tool sub");
  EXPECT_EQ(p.positional, (std::vector<std::string>{"set", "--not-an-option"}));
  EXPECT_EQ(p.value("out"), "a.yaml");
  EXPECT_EQ(p.integer("count", 1, 10), 3);
  EXPECT_TRUE(p.flag("json"));
  EXPECT_FALSE(p.value("missing").has_value());
  EXPECT_FALSE(p.help);
  EXPECT_FALSE(p.version);
  // A value may start with a dash; a lone "-" is an argument.
  const ParsedArgs q = parseArgs(toolSpec(), {"--out", "-x", "-"});
  EXPECT_EQ(q.value("out"), "-x");
  EXPECT_EQ(q.positional, std::vector<std::string>{"-"});
}

TEST(CommandLine, UsageErrorsNameTheOption) {
  EXPECT_EQ(usageMessage({"--frobnicate"}), "unknown option '--frobnicate'");
  EXPECT_EQ(usageMessage({"--frobnicate=1"}), "unknown option '--frobnicate'");
  EXPECT_EQ(usageMessage({"-x"}), "unknown option '-x'");
  EXPECT_EQ(usageMessage({"--out"}), "option --out needs a value (FILE)");
  EXPECT_EQ(usageMessage({"--json=yes"}), "option --json takes no value");
  EXPECT_EQ(usageMessage({"--out", "a", "--out=b"}), "option --out given twice");
  EXPECT_EQ(usageMessage({"--json", "--json"}), "option --json given twice");

  const UsageError error("tool sub", "unknown option '--frobnicate'");
  EXPECT_EQ(usageErrorText(error),
            "tool: error: unknown option '--frobnicate'\n(see 'tool sub --help')\n");
}

TEST(CommandLine, HelpAndVersionStopTheParsing) {
  for (const char* help : {"-h", "--help"}) {
    const ParsedArgs p = parseArgs(toolSpec(), {"set", help, "--frobnicate", "--out"});
    EXPECT_TRUE(p.help) << help;
    EXPECT_FALSE(p.version);
  }
  const ParsedArgs v = parseArgs(toolSpec(), {"--version", "--frobnicate"});
  EXPECT_TRUE(v.version);
  // What comes before is still read: a bad option there is an error.
  EXPECT_EQ(usageMessage({"--frobnicate", "--help"}), "unknown option '--frobnicate'");
  // "--help" as the value of an option is a value.
  EXPECT_FALSE(parseArgs(toolSpec(), {"--out", "--help"}).help);

  std::ostringstream out;
  EXPECT_TRUE(answerHelpOrVersion(toolSpec(), v, "1.2.3", out));
  EXPECT_EQ(out.str(), "tool 1.2.3\n");
  out.str("");
  EXPECT_TRUE(answerHelpOrVersion(toolSpec(), parseArgs(toolSpec(), {"-h"}), "1.2.3", out));
  EXPECT_EQ(out.str(), helpText(toolSpec()));
  EXPECT_FALSE(answerHelpOrVersion(toolSpec(), parseArgs(toolSpec(), {"x"}), "1.2.3", out));
}

TEST(CommandLine, NumbersAreCheckedWithTheOptionInTheMessage) {
  const auto count = [](const std::string& text) {
    return parseArgs(toolSpec(), {"--count", text}).integer("count", 1, 100);
  };
  EXPECT_EQ(count("+7"), 7);
  EXPECT_EQ(count(" 100 "), 100);
  for (const char* bad : {"0", "101", "2.5", "1e2", "x", "", "3x"}) {
    try {
      count(bad);
      ADD_FAILURE() << bad;
    } catch (const UsageError& e) {
      EXPECT_EQ(std::string(e.what()),
                "--count is '" + std::string(bad) + "', expected an integer 1..100");
    }
  }
  const auto out = [](const std::string& text) {
    return parseArgs(toolSpec(), {"--out", text}).number("out", -1, 1, "a number in -1..1");
  };
  EXPECT_DOUBLE_EQ(*out("-0.5"), -0.5);
  EXPECT_DOUBLE_EQ(*out("+1"), 1);
  for (const char* bad : {"1.5", "nan", "inf", "abc", ""}) {
    EXPECT_THROW(out(bad), UsageError) << bad;
  }
  EXPECT_FALSE(parseArgs(toolSpec(), {}).number("out", 0, 1, "").has_value());
  try {
    parseInteger("probe", "COUNT", "0", 1, 9);
    ADD_FAILURE() << "COUNT 0 accepted";
  } catch (const UsageError& e) {
    EXPECT_EQ(e.command(), "probe");
    EXPECT_EQ(std::string(e.what()), "COUNT is '0', expected an integer 1..9");
  }
}

TEST(CommandLine, HelpIsLaidOutForHelp2man) {
  const std::string help = helpText(toolSpec());
  const std::vector<std::string> lines = linesOf(help);
  ASSERT_GE(lines.size(), 10u);
  EXPECT_EQ(lines[0], "Usage: tool sub DATASET [OPTION]...");
  EXPECT_EQ(lines[1], "  or:  tool sub --list");
  EXPECT_EQ(lines[2], "Does a thing to DATASET.");
  EXPECT_NE(help.find("\nOptions:\n  --out FILE "), std::string::npos) << help;
  EXPECT_NE(help.find("\n  -h, --help "), std::string::npos) << help;
  EXPECT_NE(help.find("\n  --version "), std::string::npos) << help;
  EXPECT_NE(help.find("\n\nA note after the options.\n"), std::string::npos) << help;
  EXPECT_NE(help.find("\n\nExit status:\n  0  fine\n  2  usage error\n"), std::string::npos)
      << help;

  // Every help starts in one column; a label too long for it has its help on the next line,
  // indented at least 20 columns (help2man's rule), continued in the same column.
  std::size_t column = 0;
  for (const std::string& line : lines) {
    if (line.rfind("  --out FILE", 0) == 0) column = line.find("where the result goes");
  }
  ASSERT_GE(column, 20u) << help;
  const auto at = std::find(lines.begin(), lines.end(), "  --a-very-long-option-name-here VALUE");
  ASSERT_NE(at, lines.end()) << help;
  ASSERT_LT(at + 2, lines.end());
  EXPECT_EQ((at + 1)->find_first_not_of(' '), column) << help;
  EXPECT_EQ((at + 2)->find_first_not_of(' '), column) << help;
  for (const std::string& line : lines) {
    EXPECT_LE(line.size(), 79u) << line;
    EXPECT_TRUE(line.empty() || line.back() != ' ') << "'" << line << "'";
  }
}

}  // namespace
}  // namespace pickcell::io
