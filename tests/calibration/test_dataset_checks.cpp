// The dataset mistakes that used to pass silently or end deep inside the solver: each is refused
// (or warned about) naming the file, line and key, before anything is solved, and the solver's
// own log never reaches stderr. The library and the real `pickcell calibrate`.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "io/errors.hpp"
#include "sim/synth_cell.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::runPickcell;
using pickcell::testing::RunResult;
using pickcell::testing::TempDir;

// A small rendered eye-to-hand cell (no outliers) in dir/calibration; camera.yaml holds the
// nominal lens with calibrated: false at line 8.
fs::path renderCell(const TempDir& dir, int samples, int width = 640, int height = 400,
                    std::uint64_t seed = 11) {
  sim::SceneConfig config;
  config.calibration_samples = samples;
  config.validation_samples = 2;
  config.outliers = 0;
  config.seed = seed;
  sim::setImageSize(config, width, height);
  sim::writeDataset(sim::generateCell(config), dir.path());
  return dir / "calibration";
}

// Replaces line `number` (1-based) of `file`.
void replaceLine(const fs::path& file, int number, const std::string& text) {
  std::istringstream in(testing::readFile(file));
  std::string out;
  std::string line;
  for (int i = 1; std::getline(in, line); ++i) out += (i == number ? text : line) + "\n";
  std::ofstream(file, std::ios::binary | std::ios::trunc) << out;
}

std::string lineOf(const fs::path& file, int number) {
  std::istringstream in(testing::readFile(file));
  std::string line;
  for (int i = 1; std::getline(in, line); ++i) {
    if (i == number) return line;
  }
  return {};
}

template <typename Fn>
void expectInputError(Fn fn, const std::string& file_end, int line, const std::string& key,
                      const std::string& fragment) {
  try {
    fn();
    ADD_FAILURE() << "no InputError (expected " << fragment << ")";
  } catch (const InputError& e) {
    EXPECT_TRUE(e.file().size() >= file_end.size() &&
                e.file().compare(e.file().size() - file_end.size(), file_end.size(), file_end) == 0)
        << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// Every stderr line is pickcell's own ("pickcell: ..."): nothing from glog, Ceres or OpenCV.
void expectOnlyOwnLines(const std::string& err) {
  std::istringstream in(err);
  std::string line;
  int count = 0;
  while (std::getline(in, line)) {
    ++count;
    EXPECT_EQ(line.rfind("pickcell: ", 0), 0u) << "foreign line: " << line << "\nin:\n" << err;
  }
  EXPECT_LT(count, 30) << err;
}

class SmallCell : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("pickcell-dataset-checks");
    set_ = new fs::path(renderCell(*dir_, 4));
  }
  static void TearDownTestSuite() {
    delete set_;
    delete dir_;
  }
  // A copy of the 4-sample dataset to damage.
  fs::path copy() const {
    fs::copy(*set_, work_.path() / "set", fs::copy_options::recursive);
    return work_.path() / "set";
  }

  static TempDir* dir_;
  static fs::path* set_;
  TempDir work_{"pickcell-dataset-checks-copy"};
};
TempDir* SmallCell::dir_ = nullptr;
fs::path* SmallCell::set_ = nullptr;

// The research report's 4-pose solve had 1 sigma 7.5 mm: it calibrates, but says so.
TEST_F(SmallCell, FourSamplesCalibrateWithAWarningNamingTheCountAndTheRecommendation) {
  const Dataset dataset = loadDataset(*set_);
  const DatasetSolve solve = solveDataset(dataset, defaultIntrinsicsMode(dataset), 1);
  ASSERT_EQ(solve.result.status, Status::kSuccess) << solve.result.message;
  const std::vector<std::string> warnings = solveWarnings(dataset, solve.record);
  ASSERT_EQ(warnings.size(), 1u);
  const std::string& w = warnings.front();
  EXPECT_EQ(w.rfind(dataset.poses_file + ": the calibration rests on 4 samples (4 rows, 4 "
                                         "detected), 1 sigma ",
                    0),
            0u)
      << w;
  EXPECT_NE(w.find("it needs at least 15 to be trustworthy, 20 to 200 are recommended"),
            std::string::npos)
      << w;

  CalibrationRecord enough = solve.record;
  enough.used = kRecommendedMinSamples;
  EXPECT_TRUE(solveWarnings(dataset, enough).empty());
}

TEST_F(SmallCell, FixedIntrinsicsWithANominalCameraFileIsAnErrorNamingFileLineAndKey) {
  const fs::path set = copy();
  ASSERT_EQ(lineOf(set / "camera.yaml", 8), "calibrated: false");
  const Dataset dataset = loadDataset(set);
  expectInputError(
      [&] {
        solverOptions(dataset, IntrinsicsMode::kFixed, {640, 400});
      },
      "camera.yaml", 8, "calibrated",
      "is false (nominal values), but --intrinsics "
      "fixed would use them as they are");
  EXPECT_NO_THROW(solverOptions(dataset, IntrinsicsMode::kRefine, {640, 400}));
  EXPECT_NO_THROW(solverOptions(dataset, IntrinsicsMode::kEstimate, {640, 400}));

  // The real command: exit 2, the message, no file written.
  const RunResult r = runPickcell({"calibrate", set.string(), "--intrinsics", "fixed"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("pickcell: error: " + (set / "camera.yaml").string() +
                       ":8: key 'calibrated': is false"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(set / "calibration.yaml"));

  replaceLine(set / "camera.yaml", 8, "calibrated: true");
  EXPECT_NO_THROW(solverOptions(loadDataset(set), IntrinsicsMode::kFixed, {640, 400}));
}

TEST_F(SmallCell, ARepeatedRowOrAnAbsurdNumberStopsTheRealCommandBeforeDetection) {
  const fs::path set = copy();
  const std::string row = lineOf(set / "poses.csv", 3);
  std::ofstream(set / "poses.csv", std::ios::app) << row << "\n";  // line 6 repeats line 3
  RunResult r = runPickcell({"calibrate", set.string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("poses.csv:6: key 'image': repeats line 3"), std::string::npos) << r.err;

  replaceLine(set / "poses.csv", 6, "");
  const std::string image = row.substr(0, row.find(','));
  replaceLine(set / "poses.csv", 2, image + ",1e300,0,300,180,0,0");  // line 3's image, again
  r = runPickcell({"calibrate", set.string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("poses.csv:2: key 'x': is '1e300', expected |x| <= 1000000 mm (1 km)"),
            std::string::npos)
      << r.err;
  expectOnlyOwnLines(r.err);
}

TEST_F(SmallCell, SettingsBeyondAnyRobotLensOrBoardAreRefusedAtTheirLine) {
  const fs::path set = copy();
  std::ofstream(set / "dataset.yaml", std::ios::app) << "robot_sigma_mm: 1e300\n";
  const int sigma_line = [&] {
    std::istringstream in(testing::readFile(set / "dataset.yaml"));
    std::string line;
    int n = 0;
    while (std::getline(in, line)) ++n;
    return n;
  }();
  expectInputError([&] { loadDataset(set); }, "dataset.yaml", sigma_line, "robot_sigma_mm",
                   "is 1e+300, expected a noise level 0..100 (mm), 1 sigma per axis");
  replaceLine(set / "dataset.yaml", sigma_line, "robot_sigma_deg: 90");
  expectInputError([&] { loadDataset(set); }, "dataset.yaml", sigma_line, "robot_sigma_deg",
                   "expected a noise level 0..30 (deg)");
  replaceLine(set / "dataset.yaml", sigma_line, "");

  const std::string fx_line = lineOf(set / "camera.yaml", 3);
  ASSERT_EQ(fx_line.rfind("fx: ", 0), 0u) << fx_line;
  replaceLine(set / "camera.yaml", 3, "fx: 1e300");
  expectInputError([&] { loadDataset(set); }, "camera.yaml", 3, "fx",
                   "expected a focal length > 0 and <= 1e7 (px)");
  replaceLine(set / "camera.yaml", 3, fx_line);
  replaceLine(set / "camera.yaml", 7, "distortion: [1e30, 0, 0, 0, 0]");
  expectInputError([&] { loadDataset(set); }, "camera.yaml", 7, "distortion",
                   "expected coefficients k1, k2, p1, p2, k3 within +-1000");
}

TEST(TargetBeyondAnyBoard, ALengthOver10MetresIsRefusedAtItsLine) {
  TempDir dir;
  dir.write("target.yaml", "type: chessboard\nrows: 6\ncols: 9\nspacing_mm: 1e300\n");
  expectInputError([&] { vision::loadTargetFile((dir / "target.yaml").string()); }, "target.yaml",
                   4, "spacing_mm", "expected a length > 0 and <= 10000 (mm)");
}

// Half the rows 1 km out (within the read-time limits): the solver meets singular steps, which
// Ceres reports through glog on stderr unless told not to. Only pickcell's own lines appear.
TEST(SolverLog, NeverReachesStderr) {
  TempDir dir;
  const fs::path set = renderCell(dir, 20, 960, 600, 1);  // pickcell-synth --seed 1's cell
  for (int line = 2; line <= 12; ++line) {
    std::string row = lineOf(set / "poses.csv", line);
    const auto first = row.find(',');
    const auto second = row.find(',', first + 1);
    replaceLine(set / "poses.csv", line, row.substr(0, first) + ",999999" + row.substr(second));
  }
  const RunResult r = runPickcell({"calibrate", set.string()});
  EXPECT_NE(r.exit_code, 0) << r.err;
  expectOnlyOwnLines(r.err);
}

}  // namespace
}  // namespace pickcell::calibration
