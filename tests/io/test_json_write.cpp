// The JSON writer: layout, key order, the number format and strings (escapes, invalid UTF-8).
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "io/json_write.hpp"

namespace pickcell::io::json_write {
namespace {

TEST(JsonWrite, LayoutAndKeyOrder) {
  Document doc = {{"zeta", 1}, {"alpha", "a"}, {"empty_list", Document::array()}};
  doc["empty_map"] = Document::object();
  doc["numbers"] = {1.0, 0.5, -2};
  doc["maps"] = Document::array({{{"b", true}, {"a", nullptr}}, Document::object()});
  doc["nested"] = {{"list", {{1, 2}, {3}}}};
  EXPECT_EQ(toJson(doc),
            "{\n"
            "  \"zeta\": 1,\n"
            "  \"alpha\": \"a\",\n"
            "  \"empty_list\": [],\n"
            "  \"empty_map\": {},\n"
            "  \"numbers\": [1, 0.5, -2],\n"
            "  \"maps\": [\n"
            "    {\n"
            "      \"b\": true,\n"
            "      \"a\": null\n"
            "    },\n"
            "    {}\n"
            "  ],\n"
            "  \"nested\": {\n"
            "    \"list\": [\n"
            "      [1, 2],\n"
            "      [3]\n"
            "    ]\n"
            "  }\n"
            "}\n");
  EXPECT_EQ(toJson(Document(3)), "3\n");
  EXPECT_EQ(toJson(Document::array()), "[]\n");
}

TEST(JsonWrite, OutputParsesBackToTheSameDocument) {
  const Document doc = {{"b", {1.5, 2, "x"}}, {"a", {{"c", 1e-300}, {"d", "caf\xC3\xA9"}}}};
  const Document back = Document::parse(toJson(doc));
  EXPECT_EQ(back, doc);
  EXPECT_EQ(back.begin().key(), "b");  // order kept
}

// nlohmann's dump() writes 1.0 as "1.0", -0.0 as "-0.0" and 1e-4 as "0.0001"; the project's files
// have always used std::to_chars' shortest form, so the writer formats numbers itself.
TEST(JsonWrite, NumbersAreShortestRoundTrip) {
  EXPECT_EQ(Document(1.0).dump(), "1.0");  // why numberText exists
  EXPECT_EQ(Document(1e-4).dump(), "0.0001");
  const std::pair<double, const char*> cases[] = {
      {0.0, "0"},
      {-0.0, "0"},
      {1.0, "1"},
      {-1.0, "-1"},
      {0.1, "0.1"},
      {2.0 / 3.0, "0.6666666666666666"},
      {100.0, "100"},
      {1e17, "1e+17"},
      {1e21, "1e+21"},
      {123456789012345678.0, "123456789012345680"},
      {1e-5, "1e-05"},
      {0.0001, "1e-04"},
      {0.001, "0.001"},
      {1e-300, "1e-300"},
      {5e-324, "5e-324"},
      {1.7976931348623157e308, "1.7976931348623157e+308"},
      {607.5931396484375, "607.5931396484375"},
      {std::numeric_limits<double>::quiet_NaN(), "null"},
      {std::numeric_limits<double>::infinity(), "null"},
      {-std::numeric_limits<double>::infinity(), "null"},
  };
  for (const auto& [value, text] : cases) EXPECT_EQ(numberText(value), text) << text;
  // In a document: floating-point values as above, integers as integers.
  const Document doc = {{"nan", std::nan("")}, {"int", 7}, {"float", 7.0}, {"big", 1ull << 63}};
  EXPECT_EQ(
      toJson(doc),
      "{\n  \"nan\": null,\n  \"int\": 7,\n  \"float\": 7,\n  \"big\": 9223372036854775808\n}\n");
}

TEST(JsonWrite, NumbersReadBackExactly) {
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<std::uint64_t> bits;
  for (int i = 0; i < 100000; ++i) {
    double v = 0;
    const std::uint64_t b = bits(rng);
    std::memcpy(&v, &b, sizeof v);
    if (!std::isfinite(v)) continue;
    const std::string text = numberText(v);
    EXPECT_EQ(std::strtod(text.c_str(), nullptr), v) << text;
    EXPECT_EQ(Document::parse(text).get<double>(), v) << text;
  }
}

TEST(JsonWrite, StringsAreEscaped) {
  EXPECT_EQ(quoted("plain"), "\"plain\"");
  EXPECT_EQ(quoted("quote\" back\\slash"), "\"quote\\\" back\\\\slash\"");
  EXPECT_EQ(quoted("\t\n\r\b\f"), "\"\\t\\n\\r\\b\\f\"");
  EXPECT_EQ(quoted(std::string("\x01\x1f\0", 3)), "\"\\u0001\\u001f\\u0000\"");
  EXPECT_EQ(quoted("caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80"),
            "\"caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80\"");  // valid UTF-8 as it is
  EXPECT_EQ(quoted("a/b"), "\"a/b\"");
}

// A report must never fail on a file name: invalid UTF-8 becomes U+FFFD instead of the
// type_error nlohmann's default (strict) handler throws.
TEST(JsonWrite, InvalidUtf8BecomesReplacementCharacters) {
  const std::string bad = "bad\xFFutf8";
  EXPECT_THROW(static_cast<void>(Document(bad).dump()), nlohmann::json::type_error);
  const std::string fffd = "\xEF\xBF\xBD";
  EXPECT_EQ(quoted(bad), "\"bad" + fffd + "utf8\"");
  EXPECT_EQ(quoted("\xE2\x82"), "\"" + fffd + "\"");                    // cut short at the end
  EXPECT_EQ(quoted("\xE2\x82x"), "\"" + fffd + "x\"");                  // cut short before 'x'
  EXPECT_EQ(quoted("\xC0\xAF"), "\"" + fffd + fffd + "\"");             // overlong '/'
  EXPECT_EQ(quoted("\xED\xA0\x80"), "\"" + fffd + fffd + fffd + "\"");  // a surrogate
  Document doc = {{"image\xFE", "x\x80y"}};
  std::string json;
  ASSERT_NO_THROW(json = toJson(doc));
  EXPECT_EQ(json, "{\n  \"image" + fffd + "\": \"x" + fffd + "y\"\n}\n");
  Document parsed;
  EXPECT_NO_THROW(parsed = Document::parse(json));  // valid JSON and UTF-8
  EXPECT_EQ(parsed.begin().value(), "x" + fffd + "y");
}

TEST(JsonWrite, ScalarText) {
  EXPECT_EQ(scalarText(Document()), "null");
  EXPECT_EQ(scalarText(Document(false)), "false");
  EXPECT_EQ(scalarText(Document(-3)), "-3");
  EXPECT_EQ(scalarText(Document(0.25)), "0.25");
  EXPECT_EQ(scalarText(Document("a\"b")), "\"a\\\"b\"");
  EXPECT_EQ(scalarText(Document::array()), "");
}

}  // namespace
}  // namespace pickcell::io::json_write
