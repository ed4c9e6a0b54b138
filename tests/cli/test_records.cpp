// `pickcell records`: the listing of a records ring as pickcelld leaves it (files written here in
// the documented format): one line per record, the failures alone, the JSON array, a state
// directory or the records directory itself, and damaged or missing input.
#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/records_command.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::cli {
namespace {

using pickcell::testing::TempDir;

std::string recordJson(int id, const std::string& result, bool image, const std::string& setpoint) {
  char name[16];
  std::snprintf(name, sizeof name, "%08d", id);
  const std::string stem = name;
  return "{\n  \"format\": \"pickcell-record-1\",\n  \"id\": " + std::to_string(id) +
         ",\n  \"time\": \"2024-05-01T12:34:5" + std::to_string(id % 10) +
         ".789Z\",\n  \"request_id\": " + std::to_string(100 + id) +
         ",\n  \"command\": \"locate_and_pick\",\n  \"command_code\": 1,\n  \"job\": 2,\n"
         "  \"result\": \"" +
         result +
         "\",\n  \"result_code\": 0,\n  \"detail\": \"\",\n"
         "  \"published\": true,\n  \"pose_convention\": \"xyz_mm_rpy_deg\",\n"
         "  \"setpoint\": " +
         setpoint +
         ",\n  \"reprojection_rms_px\": 0.2,\n"
         "  \"grab_ms\": 10,\n  \"detect_ms\": 20,\n  \"pnp_ms\": 1,\n  \"total_ms\": " +
         std::to_string(30 + id) +
         ",\n  \"detected_points\": 44,\n"
         "  \"calibration_id\": \"0123456789ab\",\n  \"image\": " +
         (image ? "\"" + stem + ".png\"" : "null") +
         ",\n  \"overlay\": " + (image ? "\"" + stem + ".overlay.png\"" : "null") + "\n}\n";
}

constexpr const char* kSetpoint =
    "{\"x\": 400.5, \"y\": -20, \"z\": 150, \"roll\": 180, \"pitch\": 0, \"yaw\": 30}";

// A state directory with records/: 1 success (image pruned), 2 failure with image, 3 success
// with image, 11 failure whose image file has gone.
void writeRing(const TempDir& state) {
  state.write("records/00000001.json", recordJson(1, "success", false, kSetpoint));
  state.write("records/00000002.json", recordJson(2, "target_not_found", true, "null"));
  state.write("records/00000002.png", "png");
  state.write("records/00000002.overlay.png", "png");
  state.write("records/00000003.json", recordJson(3, "success", true, kSetpoint));
  state.write("records/00000003.png", "png");
  state.write("records/00000011.json", recordJson(11, "camera_fault", true, "null"));
  state.write("records/notes.json", "{}");  // not a record name: ignored
}

struct Listing {
  int code = -1;
  std::string out;
  std::string err;
};

Listing records(const std::vector<std::string>& args) {
  std::ostringstream out;
  std::ostringstream err;
  const Console console{out, err, false};
  Listing listing;
  listing.code = runRecords(io::parseArgs(recordsSpec(), args), console);
  listing.out = out.str();
  listing.err = err.str();
  return listing;
}

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

bool has(const std::string& text, const std::string& what) {
  return text.find(what) != std::string::npos;
}

TEST(RecordsCommand, ListsOneLinePerRecordOldestFirst) {
  TempDir state;
  writeRing(state);
  const Listing listing = records({state.path().string()});
  ASSERT_EQ(listing.code, 0) << listing.err;
  const std::vector<std::string> lines = linesOf(listing.out);
  ASSERT_EQ(lines.size(), 5u) << listing.out;  // a header and four records, in id order
  EXPECT_TRUE(has(lines[0], "id") && has(lines[0], "result") && has(lines[0], "setpoint"));
  EXPECT_TRUE(has(lines[1], "       1  2024-05-01T12:34:51.789Z  success")) << lines[1];
  EXPECT_TRUE(has(lines[1], "x=400.500 y=-20.000 z=150.000 roll=180.000 pitch=0.000 yaw=30.000"))
      << lines[1];
  EXPECT_TRUE(has(lines[2], "target_not_found")) << lines[2];
  EXPECT_TRUE(has(lines[4], "      11  ")) << lines[4];
  // job, total ms and whether the image is there (11 names one that no longer exists).
  const auto columns = [](const std::string& line) {
    std::istringstream in(line);
    std::vector<std::string> out;
    for (std::string word; in >> word;) out.push_back(word);
    return out;
  };
  const std::vector<std::string> first = columns(lines[1]);
  ASSERT_GE(first.size(), 6u);
  EXPECT_EQ(first[3], "2");
  EXPECT_EQ(first[4], "31");
  EXPECT_EQ(first[5], "no");
  EXPECT_EQ(columns(lines[2])[5], "yes");
  EXPECT_EQ(columns(lines[3])[5], "yes");
  EXPECT_EQ(columns(lines[4])[5], "no");
  EXPECT_EQ(columns(lines[2]).back(), "-");  // no setpoint for a failure
  EXPECT_TRUE(listing.err.empty()) << listing.err;
}

TEST(RecordsCommand, FailuresOnlyAndJson) {
  TempDir state;
  writeRing(state);
  const Listing failures = records({state.path().string(), "--failures"});
  ASSERT_EQ(failures.code, 0) << failures.err;
  const std::vector<std::string> lines = linesOf(failures.out);
  ASSERT_EQ(lines.size(), 3u) << failures.out;
  EXPECT_TRUE(has(lines[1], "target_not_found"));
  EXPECT_TRUE(has(lines[2], "camera_fault"));

  // The records directory itself works too; --json gives the stored objects in id order.
  const Listing json = records({(state / "records").string(), "--json", "--failures"});
  ASSERT_EQ(json.code, 0) << json.err;
  const nlohmann::json array = nlohmann::json::parse(json.out);
  ASSERT_TRUE(array.is_array());
  ASSERT_EQ(array.size(), 2u);
  EXPECT_EQ(array[0]["id"], 2);
  EXPECT_EQ(array[0]["image"], "00000002.png");
  EXPECT_EQ(array[1]["id"], 11);
  EXPECT_EQ(array[1]["result"], "camera_fault");
  const nlohmann::json all = nlohmann::json::parse(records({state.path().string(), "--json"}).out);
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(all[0]["setpoint"]["x"], 400.5);
}

TEST(RecordsCommand, EmptyDamagedAndMissingInput) {
  TempDir state;
  const Listing empty = records({state.path().string()});
  EXPECT_EQ(empty.code, 0);
  EXPECT_TRUE(has(empty.out, "no records in")) << empty.out;
  EXPECT_EQ(records({state.path().string(), "--json"}).out, "[]\n");

  // A damaged record is named on stderr; the others are still listed.
  writeRing(state);
  state.write("records/00000004.json", "{\"id\": 4, \"resu");
  const Listing damaged = records({state.path().string()});
  EXPECT_EQ(damaged.code, 0);
  EXPECT_TRUE(has(damaged.err, "00000004.json")) << damaged.err;
  EXPECT_EQ(linesOf(damaged.out).size(), 5u) << damaged.out;

  EXPECT_THROW(records({(state / "nowhere").string()}), InputError);
  EXPECT_THROW(records({}), io::UsageError);
  EXPECT_THROW(records({state.path().string(), "extra"}), io::UsageError);
  EXPECT_THROW(records({state.path().string(), "--all"}), io::UsageError);
}

// The message of the InputError `records` throws for `args`, or "".
std::string inputError(const std::vector<std::string>& args) {
  try {
    records(args);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(RecordsCommand, APathThatIsNoDirectorySaysWhatItIs) {
  TempDir state;
  state.write("records.txt", "not a directory");
  const std::string file = (state / "records.txt").string();
  EXPECT_EQ(inputError({file}), file +
                                    ": is a file, expected a directory: pickcelld's state "
                                    "directory holding records/, or a records directory");
  const std::string missing = (state / "nowhere").string();
  EXPECT_EQ(inputError({missing}), missing +
                                       ": does not exist, expected a directory: pickcelld's "
                                       "state directory holding records/, or a records directory");
}

}  // namespace
}  // namespace pickcell::cli
