// What an acceptance script gates on: `verify --max-position-mm/--max-rotation-deg` (exit 1 and
// the limit named when the max |error| exceeds it, with the held-out samples and with
// --leave-one-out), `calibrate --quiet` (one result line, warnings and errors only), and
// --help/--version of every pickcell command the main help lists.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "sim/synth_cell.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::cli {
namespace {

using testing::RunResult;
using testing::TempDir;

struct Output {
  int code = -1;
  std::string out;
  std::string err;
};

// In process: each run of the binary costs about a second of library loading.
Output pickcell(const std::vector<std::string>& args) {
  std::ostringstream out;
  std::ostringstream err;
  Output o;
  o.code = run(args, Console{out, err, false}, "9.8.7");
  o.out = out.str();
  o.err = err.str();
  return o;
}

std::string text(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6f", value);
  return buffer;
}

int countOf(const std::string& haystack, const std::string& needle) {
  int n = 0;
  for (auto at = haystack.find(needle); at != std::string::npos; at = haystack.find(needle, at + 1))
    ++n;
  return n;
}

// A small rendered cell: 16 calibration views, 6 validation views with the true poses.
class Gates : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("pickcell-gates");
    sim::SceneConfig config;
    config.calibration_samples = 16;
    config.validation_samples = 6;
    config.outliers = 0;
    config.seed = 5;
    sim::setImageSize(config, 640, 480);
    sim::writeDataset(sim::generateCell(config), dir_->path());
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string calibrationSet() { return (*dir_ / "calibration").string(); }
  static std::string validationSet() { return (*dir_ / "validation").string(); }
  static std::string calibrationFile() { return (*dir_ / "cal.yaml").string(); }

  static TempDir* dir_;
};
TempDir* Gates::dir_ = nullptr;

TEST_F(Gates, CalibrateQuietPrintsOneResultLine) {
  const Output loud = pickcell({"calibrate", calibrationSet(), "--out", calibrationFile()});
  ASSERT_EQ(loud.code, 0) << loud.err;
  EXPECT_GT(countOf(loud.out, "\n"), 10) << loud.out;  // the summary table

  // The second run reuses the detections: a note without --quiet, none with it.
  const Output again = pickcell({"calibrate", calibrationSet(), "--out", calibrationFile()});
  EXPECT_NE(again.err.find("pickcell: note: reused 16 of 16"), std::string::npos) << again.err;
  const Output quiet =
      pickcell({"calibrate", calibrationSet(), "--out", calibrationFile(), "--quiet"});
  ASSERT_EQ(quiet.code, 0) << quiet.err;
  std::istringstream messages(quiet.err);  // warnings and errors only
  for (std::string line; std::getline(messages, line);) {
    EXPECT_EQ(line.rfind("pickcell: warning: ", 0), 0u) << line;
  }
  EXPECT_EQ(countOf(quiet.out, "\n"), 1) << quiet.out;
  EXPECT_EQ(quiet.out.rfind("calibrated: 16 of 16 images used (0 outliers), reprojection ", 0), 0u)
      << quiet.out;
  EXPECT_NE(quiet.out.find(" px RMS, base_T_camera 1-sigma "), std::string::npos) << quiet.out;
  EXPECT_NE(quiet.out.find("; written to " + calibrationFile() + "\n"), std::string::npos)
      << quiet.out;

  // Errors still show.
  const Output missing = pickcell({"calibrate", (*dir_ / "nothing").string(), "--quiet"});
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("pickcell: error: "), std::string::npos) << missing.err;
}

TEST_F(Gates, VerifyExitsOneWhenTheMaxErrorExceedsALimit) {
  ASSERT_EQ(pickcell({"calibrate", calibrationSet(), "--out", calibrationFile(), "--quiet"}).code,
            0);
  const std::vector<std::string> verify = {"verify", validationSet(), "--calibration",
                                           calibrationFile()};
  const auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = verify;
    args.insert(args.end(), extra.begin(), extra.end());
    return pickcell(args);
  };
  const Output plain = with({"--json"});
  ASSERT_EQ(plain.code, 0) << plain.err;
  const YAML::Node doc = YAML::Load(plain.out);
  EXPECT_FALSE(doc["limits"].IsDefined());
  const double max_mm = doc["max_abs"]["position_mm"].as<double>();
  const double max_deg = doc["max_abs"]["rotation_deg"].as<double>();
  ASSERT_GT(max_mm, 0);
  ASSERT_GT(max_deg, 0);

  // Just above the max |error|: passes, and says so.
  const Output pass =
      with({"--max-position-mm", text(max_mm * 1.01), "--max-rotation-deg", text(max_deg * 1.01)});
  EXPECT_EQ(pass.code, 0) << pass.err;
  EXPECT_NE(pass.err.find("pickcell: note: within the limits over 6 samples"), std::string::npos)
      << pass.err;

  // Just below the max position error: exit 1, naming that limit only.
  const Output position =
      with({"--max-position-mm", text(max_mm * 0.99), "--max-rotation-deg", text(max_deg * 1.01)});
  EXPECT_EQ(position.code, 1);
  EXPECT_NE(position.err.find("pickcell: error: accuracy check failed: max |position error| "),
            std::string::npos)
      << position.err;
  EXPECT_NE(position.err.find("exceeds --max-position-mm"), std::string::npos) << position.err;
  EXPECT_EQ(position.err.find("--max-rotation-deg"), std::string::npos) << position.err;
  EXPECT_NE(position.out.find("Accuracy check"), std::string::npos);  // the table still printed

  const Output rotation = with({"--max-rotation-deg", text(max_deg * 0.99), "--json"});
  EXPECT_EQ(rotation.code, 1);
  EXPECT_NE(rotation.err.find("max |rotation angle| "), std::string::npos) << rotation.err;
  EXPECT_NE(rotation.err.find("exceeds --max-rotation-deg"), std::string::npos) << rotation.err;
  const YAML::Node failed = YAML::Load(rotation.out);
  EXPECT_FALSE(failed["limits"]["passed"].as<bool>());
  EXPECT_TRUE(failed["limits"]["max_position_mm"].IsNull());
  EXPECT_NEAR(failed["limits"]["max_rotation_deg"].as<double>(), max_deg * 0.99, 1e-6);

  const Output bad = with({"--max-position-mm", "-1"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--max-position-mm is '-1', expected a distance in mm >= 0"),
            std::string::npos)
      << bad.err;
  EXPECT_NE(bad.err.find("(see 'pickcell verify --help')"), std::string::npos) << bad.err;
}

TEST_F(Gates, LeaveOneOutGatesOnTheSameStatistic) {
  const Output loo = pickcell({"verify", calibrationSet(), "--leave-one-out", "--intrinsics",
                               "refine", "--max-position-mm", "0.000001"});
  EXPECT_EQ(loo.code, 1) << loo.err;
  EXPECT_NE(loo.out.find("Accuracy check (leave-one-out"), std::string::npos) << loo.out;
  EXPECT_NE(loo.err.find("exceeds --max-position-mm 0.0000"), std::string::npos) << loo.err;
  EXPECT_NE(loo.err.find("(over 16 samples)"), std::string::npos) << loo.err;
  const Output generous = pickcell({"verify", calibrationSet(), "--leave-one-out", "--intrinsics",
                                    "refine", "--max-position-mm", "1000"});
  EXPECT_EQ(generous.code, 0) << generous.err;
}

TEST(Calibrate, QuietStillPrintsWarnings) {
  TempDir dir;
  sim::SceneConfig config;
  config.calibration_samples = 4;  // a solution, but not a trustworthy one
  config.validation_samples = 0;
  config.outliers = 0;
  sim::setImageSize(config, 640, 480);
  sim::writeDataset(sim::generateCell(config), dir.path());
  const Output quiet = pickcell({"calibrate", (dir / "calibration").string(), "--quiet"});
  EXPECT_EQ(quiet.code, 0) << quiet.err;
  EXPECT_NE(quiet.err.find("pickcell: warning: "), std::string::npos) << quiet.err;
  EXPECT_NE(quiet.err.find("rests on 4 samples"), std::string::npos) << quiet.err;
  EXPECT_EQ(countOf(quiet.out, "\n"), 1) << quiet.out;
}

TEST(Commands, EveryCommandAnswersHelpAndVersion) {
  // Every command the main help lists ("calibrate DATASET": its first word), but help.
  std::vector<std::string> commands;
  for (const io::HelpEntry& entry : mainSpec().commands) {
    const std::string word = entry.label.substr(0, entry.label.find(' '));
    if (word != "help") commands.push_back(word);
  }
  ASSERT_GE(commands.size(), 6u);
  for (const std::string& command : commands) {
    const Output help = pickcell({command, "--help"});
    EXPECT_EQ(help.code, 0) << command;
    EXPECT_EQ(help.out.rfind("Usage: pickcell " + command + " ", 0), 0u) << help.out;
    EXPECT_NE(help.out.find("\nOptions:\n  --"), std::string::npos) << help.out;
    EXPECT_NE(help.out.find("\n  -h, --help "), std::string::npos) << help.out;
    EXPECT_NE(help.out.find("\nExit status:\n  0  "), std::string::npos) << help.out;
    EXPECT_EQ(help.err, "");
    EXPECT_EQ(pickcell({command, "-h"}).out, help.out);
    EXPECT_EQ(pickcell({"help", command}).out, help.out);
    const Output version = pickcell({command, "--version"});
    EXPECT_EQ(version.code, 0);
    EXPECT_EQ(version.out, "pickcell 9.8.7\n");
    const Output bad = pickcell({command, "--no-such-option"});
    EXPECT_EQ(bad.code, 2);
    EXPECT_EQ(bad.out, "");
    EXPECT_EQ(bad.err, "pickcell: error: unknown option '--no-such-option'\n(see 'pickcell " +
                           command + " --help')\n");
  }
  EXPECT_EQ(pickcell({"--version"}).out, "pickcell 9.8.7\n");
  const Output top = pickcell({"--frobnicate"});
  EXPECT_EQ(top.code, 2);
  EXPECT_EQ(top.err, "pickcell: error: unknown option '--frobnicate'\n(see 'pickcell --help')\n");
  EXPECT_EQ(pickcell({"help", "nope"}).code, 2);

  // The binary prints its build's version.
  const RunResult binary = testing::runPickcell({"--version"});
  EXPECT_EQ(binary.exit_code, 0);
  EXPECT_EQ(binary.out.rfind("pickcell ", 0), 0u) << binary.out;
  EXPECT_GT(binary.out.size(), std::string("pickcell \n").size()) << binary.out;
}

}  // namespace
}  // namespace pickcell::cli
