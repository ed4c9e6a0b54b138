// `pickcell plan`, run as the real binary: the CSV reads back as the planned poses in the chosen
// convention, the pasteable list and summary, refusals of bad options and files with what was
// expected, and a cell that admits no plan.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "calibration/dataset.hpp"
#include "calibration/pose_plan.hpp"
#include "cli/commands.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::cli {
namespace {

using pickcell::testing::runPickcell;
using pickcell::testing::TempDir;

const std::string kCamera =
    "width: 1920\nheight: 1200\nfx: 2375\nfy: 2375\ncx: 960\ncy: 600\ncalibrated: false\n";
const std::string kTarget =
    "type: circles_asymmetric\nrows: 7\ncols: 9\nspacing_mm: 20\ndiameter_mm: 12\n";
const std::string kBaseTCamera = "650,-120,1150,172,4,92";
const std::string kFlangeTTarget = "-165,-58,42,-3,0,7";
const std::string kReach = "300,-500,-200,1000,300,750";

struct Cell {
  TempDir dir{"pickcell-plan"};
  Cell() {
    dir.write("camera.yaml", kCamera);
    dir.write("target.yaml", kTarget);
  }
  std::vector<std::string> args(std::vector<std::string> extra = {}) const {
    std::vector<std::string> a = {"plan",
                                  "--camera",
                                  (dir / "camera.yaml").string(),
                                  "--target",
                                  (dir / "target.yaml").string(),
                                  "--base-T-camera",
                                  kBaseTCamera,
                                  "--flange-T-target",
                                  kFlangeTTarget,
                                  "--reach",
                                  kReach};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }
};

std::vector<std::vector<std::string>> csvRows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::istringstream fs(line);
    std::string field;
    while (std::getline(fs, field, ',')) fields.push_back(field);
    rows.push_back(fields);
  }
  return rows;
}

// The same plan computed in-process, to compare the CSV with.
calibration::Plan expectedPlan(const Cell& cell, int count) {
  calibration::PlanRequest r;
  r.camera = vision::loadCameraFile(cell.dir / "camera.yaml");
  r.target = vision::loadTargetFile((cell.dir / "target.yaml").string());
  r.base_T_camera = geometry::fromXyzMmRpyDeg({650, -120, 1150, 172, 4, 92});
  r.flange_T_target = geometry::fromXyzMmRpyDeg({-165, -58, 42, -3, 0, 7});
  r.reach_min = Eigen::Vector3d(300, -500, -200);
  r.reach_max = Eigen::Vector3d(1000, 300, 750);
  r.count = count;
  return calibration::planPoses(r);
}

// Reads the CSV back in `convention` and checks it against the plan, row by row.
void expectCsvIsThePlan(const std::string& csv, geometry::PoseConvention convention,
                        const calibration::Plan& plan, double mm_tolerance) {
  const auto rows = csvRows(csv);
  ASSERT_EQ(rows.size(), plan.poses.size() + 1);
  std::vector<std::string> header = {"index"};
  for (const auto& name : geometry::columnNames(convention)) header.push_back(name);
  EXPECT_EQ(rows[0], header);
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    const auto& row = rows[i + 1];
    ASSERT_EQ(row.size(), header.size()) << "row " << i + 1;
    EXPECT_EQ(row[0], std::to_string(i + 1));
    std::vector<double> values;
    for (std::size_t k = 1; k < row.size(); ++k) values.push_back(std::stod(row[k]));
    const geometry::Transform read = geometry::fromValues(convention, values);
    EXPECT_LT(geometry::translationDistance(read, plan.poses[i].base_T_flange), mm_tolerance);
    EXPECT_LT(geometry::rotationAngleDeg(read, plan.poses[i].base_T_flange), 0.002);
  }
}

TEST(PlanCommand, WritesTheCsvAndPrintsAPasteableList) {
  Cell cell;
  const auto out = cell.dir / "poses.csv";
  const auto r = runPickcell(cell.args({"--count", "12", "--out", out.string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const calibration::Plan plan = expectedPlan(cell, 12);
  ASSERT_TRUE(plan.ok) << plan.message;
  expectCsvIsThePlan(testing::readFile(out), geometry::PoseConvention::kXyzMmRpyDeg, plan, 0.002);
  // The list: one P[i] line per pose with its numbers, then the summary.
  const auto values =
      geometry::toValues(geometry::PoseConvention::kXyzMmRpyDeg, plan.poses[0].base_T_flange);
  char first[64];
  std::snprintf(first, sizeof first, "P[1] x=%.3f y=%.3f", values[0], values[1]);
  EXPECT_NE(r.out.find(first), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("P[12] x="), std::string::npos);
  EXPECT_EQ(r.out.find("P[13]"), std::string::npos);
  EXPECT_NE(r.out.find(" roll="), std::string::npos);
  EXPECT_NE(r.out.find("(depth "), std::string::npos);
  EXPECT_NE(r.out.find("12 poses, depth "), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("wrote 12 poses"), std::string::npos) << r.err;
}

TEST(PlanCommand, WritesAnyPoseConventionIncludingMatrices) {
  Cell cell;
  const calibration::Plan plan = expectedPlan(cell, 8);
  ASSERT_TRUE(plan.ok) << plan.message;
  using geometry::PoseConvention;
  for (const PoseConvention c : geometry::allPoseConventions()) {
    if (c == PoseConvention::kXyzMmRpyDeg) continue;  // the default, checked above
    const std::string name(geometry::conventionName(c));
    SCOPED_TRACE(name);
    const auto out = cell.dir / (name + ".csv");
    const auto r =
        runPickcell(cell.args({"--count", "8", "--format", name, "--out", out.string()}));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    expectCsvIsThePlan(testing::readFile(out), c, plan, 0.002);
    EXPECT_NE(r.out.find("P[1] " + geometry::columnNames(c)[0] + "="), std::string::npos);
  }
  // A matrix row: 16 numbers, the last row 0 0 0 1, translation in mm (matrix) or m (matrix_m).
  const auto rows = csvRows(testing::readFile(cell.dir / "matrix.csv"));
  ASSERT_EQ(rows[1].size(), 17u);
  EXPECT_EQ(std::vector<std::string>(rows[1].begin() + 13, rows[1].end()),
            (std::vector<std::string>{"0.000000", "0.000000", "0.000000", "1.000000"}));
  const auto t = plan.poses[0].base_T_flange.translation();
  char x_mm[32];
  std::snprintf(x_mm, sizeof x_mm, "%.3f", t.x());
  EXPECT_EQ(rows[1][4], x_mm);
  const auto rows_m = csvRows(testing::readFile(cell.dir / "matrix_m.csv"));
  char x_m[32];
  std::snprintf(x_m, sizeof x_m, "%.6f", t.x() / 1000);
  EXPECT_EQ(rows_m[1][4], x_m);
}

TEST(PlanCommand, ThePlanIsNotADatasetPosesFile) {
  // Same flange poses as a dataset's poses.csv, but no image column: the dataset reader refuses
  // it instead of taking a plan for recorded data.
  Cell cell;
  const auto out = cell.dir / "poses.csv";
  ASSERT_EQ(runPickcell(cell.args({"--count", "3", "--out", out.string()})).exit_code, 0);
  try {
    calibration::parsePosesCsv(testing::readFile(out), out.string(),
                               geometry::PoseConvention::kXyzMmRpyDeg, cell.dir.path());
    FAIL() << "a plan was read as a dataset";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("image"), std::string::npos) << e.what();
  }
}

TEST(PlanCommand, BadOptionsNameTheOptionAndWhatWasExpected) {
  Cell cell;
  // In-process (each run of the binary costs about a second of library loading), then once
  // through the binary.
  const auto expectUsage = [&](const std::vector<std::string>& args, const std::string& text) {
    std::ostringstream out;
    std::ostringstream err;
    EXPECT_EQ(run(args, Console{out, err, false}, "test"), 2) << text;
    EXPECT_NE(err.str().find(text), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("see 'pickcell plan --help'"), std::string::npos) << err.str();
    EXPECT_EQ(out.str(), "");
  };
  expectUsage({"plan", "--camera", "c.yaml"}, "missing --base-T-camera X,Y,Z,ROLL,PITCH,YAW");
  auto a = cell.args();
  a.erase(a.begin() + 9, a.begin() + 11);  // no --reach
  expectUsage(a, "missing --reach XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX");
  a = cell.args();
  a[10] = "300,-500,-200,1000,300";
  expectUsage(a, "--reach is '300,-500,-200,1000,300': 5 numbers, expected 6 numbers");
  a = cell.args();
  a[10] = "300,-500,800,1000,300,750";
  expectUsage(a, "--reach: ZMIN is above ZMAX");
  a = cell.args();
  a[6] = "650,-120,abc,172,4,92";
  expectUsage(a, "--base-T-camera is '650,-120,abc,172,4,92': 'abc' is not a number");
  expectUsage(cell.args({"--count", "0"}), "--count is '0', expected an integer 1..10000");
  expectUsage(cell.args({"--count", "2.5"}), "--count is '2.5', expected an integer");
  expectUsage(cell.args({"--max-tilt-deg", "100"}), "--max-tilt-deg is '100', expected");
  expectUsage(cell.args({"--seed", "-1"}), "--seed is '-1', expected an integer");
  expectUsage(cell.args({"--format", "euler"}),
              "--format is 'euler', expected a pose convention: xyz_mm_rpy_deg, "
              "xyz_m_rotvec_rad, xyz_mm_quat_wxyz, xyz_m_thetau, matrix, matrix_m, "
              "xyz_m_quat_xyzw");
  expectUsage(cell.args({"--frobnicate"}), "unknown option '--frobnicate'");
  expectUsage(cell.args({"extra"}), "unexpected argument 'extra'");

  const auto r = runPickcell(cell.args({"--count", "many"}));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("pickcell: error: --count is 'many', expected an integer 1..10000"),
            std::string::npos)
      << r.err;
  const auto help = runPickcell({"plan", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Usage: pickcell plan"), std::string::npos);
  std::ostringstream main_usage;
  std::ostringstream err;
  EXPECT_EQ(run({"--help"}, Console{main_usage, err, false}, "test"), 0);
  EXPECT_NE(main_usage.str().find("  plan "), std::string::npos);
}

TEST(PlanCommand, BadFilesNameTheFileAndKey) {
  Cell cell;
  cell.dir.write("camera.yaml",
                 "width: 1920\nheight: 1200\nfy: 2375\ncx: 960\ncy: 600\n"
                 "calibrated: false\n");
  const auto r = runPickcell(cell.args());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("camera.yaml"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'fx'"), std::string::npos) << r.err;

  Cell other;
  other.dir.write("target.yaml", "type: circles_asymmetric\nrows: 7\ncols: 9\nspacing: 20\n");
  const auto t = runPickcell(other.args());
  EXPECT_EQ(t.exit_code, 2);
  EXPECT_NE(t.err.find("target.yaml"), std::string::npos) << t.err;
  EXPECT_NE(t.err.find("spacing"), std::string::npos) << t.err;

  Cell good;
  const auto missing = runPickcell(good.args({"--out", "/nonexistent-dir/plan.csv"}));
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("/nonexistent-dir/plan.csv"), std::string::npos) << missing.err;
}

TEST(PlanCommand, ACellWithoutAPlanExitsOneAndWritesNothing) {
  Cell cell;
  const auto out = cell.dir / "plan.csv";
  auto a = cell.args({"--out", out.string()});
  a[10] = "550,-220,850,750,-20,1000";  // the flange within 300 mm of the lens
  const auto r = runPickcell(a);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("pickcell: error: no plan: the board is too big for the view"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace pickcell::cli
