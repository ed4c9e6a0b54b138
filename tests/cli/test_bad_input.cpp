// The pickcell binary on bad command lines and bad datasets: exit code 2, a message naming the
// file and line/key, and no output file (an existing one is left untouched).
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "support/run_pickcell.hpp"

namespace pickcell::testing {
namespace {

namespace fs = std::filesystem;

const std::string kTarget =
    "type: circles_asymmetric\nrows: 4\ncols: 11\nspacing_mm: 20\ndiameter_mm: 12\n";
const std::string kCamera =
    "width: 640\nheight: 480\nfx: 800\nfy: 800\ncx: 320\ncy: 240\n"
    "distortion: [0, 0, 0, 0, 0]\ncalibrated: false\n";
const std::string kPoses =
    "image,x,y,z,roll,pitch,yaw\n"
    "a.png,500,0,300,180,0,0\n"
    "b.png,520,10,300,175,2,10\n"
    "c.png,480,-10,320,185,-2,-10\n";

void writeBlank(const fs::path& path, int width, int height) {
  cv::imwrite(path.string(), cv::Mat(height, width, CV_8UC1, cv::Scalar(128)));
}

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_.write("set/target.yaml", kTarget);
    dir_.write("set/camera.yaml", kCamera);
    dir_.write("set/poses.csv", kPoses);
    for (const char* name : {"a.png", "b.png", "c.png"}) writeBlank(set() / name, 640, 480);
    // An earlier result that a failed run must not touch.
    dir_.write("set/calibration.yaml", "previous result\n");
  }

  fs::path set() const { return dir_ / "set"; }

  // Runs calibrate and checks exit 2, the message fragments, and that nothing was written.
  void expectCalibrateFails(const std::vector<std::string>& extra,
                            const std::vector<std::string>& fragments, int code = 2) {
    std::vector<std::string> args = {"calibrate", set().string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult r = runPickcell(args);
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_EQ(r.err.rfind("pickcell: error: ", 0) == 0 ||
                  r.err.find("\npickcell: error: ") != std::string::npos,
              true)
        << r.err;
    for (const auto& f : fragments) EXPECT_NE(r.err.find(f), std::string::npos) << r.err;
    EXPECT_EQ(readFile(set() / "calibration.yaml"), "previous result\n");
    for (const auto& e : fs::directory_iterator(set())) {
      EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
    }
    EXPECT_TRUE(r.out.empty()) << r.out;
  }

  TempDir dir_;
};

TEST(Usage, HelpAndUsageErrors) {
  RunResult r = runPickcell({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("calibrate DATASET"), std::string::npos);
  for (const char* command : {"calibrate", "verify", "import-visp"}) {
    r = runPickcell({command, "--help"});
    EXPECT_EQ(r.exit_code, 0) << command;
    EXPECT_NE(r.out.find(std::string("Usage: pickcell ") + command), std::string::npos) << r.out;
  }
  r = runPickcell({});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("pickcell: error: no command given"), std::string::npos);
  r = runPickcell({"calibrat"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown command 'calibrat'"), std::string::npos);
  r = runPickcell({"calibrate"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("missing DATASET"), std::string::npos);
  EXPECT_NE(r.err.find("pickcell calibrate --help"), std::string::npos);
  r = runPickcell({"calibrate", "x", "--frobnicate"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown option '--frobnicate'"), std::string::npos);
  r = runPickcell({"calibrate", "x", "--out"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--out needs a value"), std::string::npos);
  r = runPickcell({"verify", "x"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give --calibration FILE"), std::string::npos);
  r = runPickcell({"verify", "x", "--calibration", "c.yaml", "--leave-one-out"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("not both"), std::string::npos);
  r = runPickcell({"import-visp", "only-one"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("expected SRC_DIR and OUT_DIR"), std::string::npos);
}

TEST_F(BadInput, MissingDataset) {
  const RunResult r = runPickcell({"calibrate", (dir_ / "nothing").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nothing: does not exist, expected a dataset directory"), std::string::npos)
      << r.err;
  dir_.write("afile", "x");
  const RunResult f = runPickcell({"calibrate", (dir_ / "afile").string()});
  EXPECT_EQ(f.exit_code, 2);
  EXPECT_NE(f.err.find("afile: is a file, expected a dataset directory"), std::string::npos)
      << f.err;
}

TEST_F(BadInput, TargetFileErrors) {
  dir_.write("set/target.yaml", kTarget + "colour: red\n");
  expectCalibrateFails({}, {"target.yaml:6: key 'colour': is not a known key"});
  dir_.write("set/target.yaml",
             "type: circles_asymmetric\nrows: 4\ncols: 11\nspacing_mm: 20\ndiameter_mm: 25\n");
  expectCalibrateFails({}, {"target.yaml:5: key 'diameter_mm'", "less than spacing_mm"});
  dir_.write("set/target.yaml", "type: chessboard\nrows: 1\ncols: 9\nspacing_mm: 20\n");
  expectCalibrateFails({}, {"target.yaml:2: key 'rows'", "at least 2"});
  dir_.write("set/target.yaml", "type: chessboard\nrows: 6\ncols: 9\n");
  expectCalibrateFails({}, {"target.yaml:1: key 'spacing_mm': is missing"});
  dir_.write("set/target.yaml", "type: [chessboard\n");
  expectCalibrateFails({}, {"target.yaml:", "not valid YAML"});
  fs::remove(set() / "target.yaml");
  expectCalibrateFails({}, {"target.yaml: file not found"});
}

TEST_F(BadInput, PosesFileErrors) {
  dir_.write("set/poses.csv", kPoses + "d.png,500,abc,300,0,0,0\n");
  expectCalibrateFails({}, {"poses.csv:5: key 'y': is 'abc', expected a number"});
  dir_.write("set/poses.csv", kPoses + "\n# comment\nd.png,500,0,300,0,0\n");
  expectCalibrateFails({}, {"poses.csv:7:", "has 6 fields, expected 7"});
  dir_.write("set/poses.csv", "image,x,y,z,rx,ry,rz\na.png,0.5,0,0.3,0,0,0\n");
  expectCalibrateFails({}, {"poses.csv:1:", "pose_format: xyz_m_rotvec_rad"});
  dir_.write("set/poses.csv",
             "image,x,y,z,roll,pitch,yaw\n"
             "a.png,0.5,0,0.3,180,0,0\nb.png,0.52,0.01,0.3,175,2,10\n");
  expectCalibrateFails({}, {"poses.csv:", "look like metres", "pose_format"});
  dir_.write("set/poses.csv", "image,x,y,z,roll,pitch,yaw\n");
  expectCalibrateFails({}, {"poses.csv: has a header but no samples"});
}

TEST_F(BadInput, OtherSettingsFiles) {
  dir_.write("set/dataset.yaml", "mount: eye_to_hand\npose_format: rpy\n");
  expectCalibrateFails({}, {"dataset.yaml:2: key 'pose_format'", "expected one of xyz_mm_rpy_deg"});
  fs::remove(set() / "dataset.yaml");
  dir_.write("set/camera.yaml",
             "width: 640\nheight: 480\nfx: -800\nfy: 800\ncx: 320\ncy: 240\n"
             "calibrated: false\n");
  expectCalibrateFails({}, {"camera.yaml:3: key 'fx'", "focal length > 0"});
}

TEST_F(BadInput, ImageProblems) {
  dir_.write("set/poses.csv", kPoses + "missing.png,500,0,300,180,0,0\n");
  expectCalibrateFails({}, {"poses.csv:5: key 'image'", "missing.png"});
  dir_.write("set/poses.csv", kPoses);
  writeBlank(set() / "b.png", 320, 240);
  expectCalibrateFails({}, {"poses.csv:3: key 'image'", "is 320x240, expected 640x480"});
  dir_.write("set/b.png", "not a png");
  expectCalibrateFails({}, {"poses.csv:3: key 'image'", "cannot read image"});
}

TEST_F(BadInput, OptionProblems) {
  expectCalibrateFails({"--intrinsics", "free"}, {"--intrinsics is 'free'"});
  fs::remove(set() / "camera.yaml");
  expectCalibrateFails({"--intrinsics", "fixed"},
                       {"needs", "camera.yaml", "--intrinsics estimate"});
  expectCalibrateFails({"--out", (dir_ / "no" / "such" / "c.yaml").string()},
                       {"c.yaml: cannot be written: directory"});
  EXPECT_FALSE(fs::exists(dir_ / "no"));
}

TEST_F(BadInput, NoTargetInAnyImageIsNoResult) {
  // Blank images: every detection fails, so there is nothing to calibrate from (exit 1).
  expectCalibrateFails({}, {"warning: ", "a.png: left out", "only 0 of 3 images show the target"},
                       1);
}

TEST_F(BadInput, VerifyCalibrationFileProblems) {
  const std::string calibration = (dir_ / "cal.yaml").string();
  RunResult r = runPickcell({"verify", set().string(), "--calibration", calibration});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cal.yaml: file not found"), std::string::npos) << r.err;

  const std::string identity = "{matrix: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}";
  const std::string camera =
      "camera: {width: 640, height: 480, fx: 800, fy: 800, cx: 320, "
      "cy: 240, distortion: [0, 0, 0, 0, 0], calibrated: true}\n";
  dir_.write("cal.yaml", "format: pickcell-calibration-1\nmount: eye_to_hand\nbase_T_camera: " +
                             identity + "\n" + camera);
  r = runPickcell({"verify", set().string(), "--calibration", calibration});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cal.yaml:1: key 'flange_T_target': is missing"), std::string::npos)
      << r.err;

  dir_.write("cal.yaml", "format: pickcell-calibration-1\nmount: eye_in_hand\nflange_T_camera: " +
                             identity + "\nbase_T_target: " + identity + "\n" + camera);
  r = runPickcell({"verify", set().string(), "--calibration", calibration});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("key 'mount': is eye_to_hand"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("eye_in_hand calibration"), std::string::npos) << r.err;
}

TEST_F(BadInput, ImportVispProblems) {
  RunResult r =
      runPickcell({"import-visp", (dir_ / "eye-to-hand").string(), (dir_ / "o").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("eye-to-hand: is not a directory"), std::string::npos) << r.err;

  // A ViSP-like folder with a broken pose file.
  dir_.write("data-eye-to-hand/franka_pose_rPe_1.yaml", "rows: 6\ncols: 1\ndata: [[1], [2]]\n");
  writeBlank(dir_ / "data-eye-to-hand" / "franka_image-1.png", 64, 48);
  r = runPickcell({"import-visp", (dir_ / "data-eye-to-hand").string(), (dir_ / "o").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("franka_pose_rPe_1.yaml:3: key 'data'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o"));

  // The mount cannot be told from a neutral folder name.
  fs::create_directories(dir_ / "neutral");
  r = runPickcell({"import-visp", (dir_ / "neutral").string(), (dir_ / "o").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give --mount"), std::string::npos) << r.err;

  // A non-empty output directory needs --force.
  dir_.write("o/keep.txt", "x");
  r = runPickcell({"import-visp", PICKCELL_DATA_DIR "/visp/data-eye-in-hand",
                   (dir_ / "o").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("not empty; use --force"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o" / "poses.csv"));
}

TEST_F(BadInput, ImportVispWarnsForEveryFileItLeavesOut) {
  // ViSP's eye-in-hand set with one pose file and another sample's image removed.
  const fs::path src = dir_ / "data-eye-in-hand";
  fs::copy(PICKCELL_DATA_DIR "/visp/data-eye-in-hand", src);
  fs::remove(src / "franka_pose_rPe_3.yaml");
  fs::remove(src / "franka_image-5.png");
  const RunResult r = runPickcell({"import-visp", src.string(), (dir_ / "o").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("pickcell: warning: " + (src / "franka_image-3.png").string() +
                       ": left out: no pose file franka_pose_rPe_3.yaml beside it\n"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("pickcell: warning: " + (src / "franka_pose_rPe_5.yaml").string() +
                       ": left out: no image franka_image-5.png beside it\n"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find("imported 6 samples into "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("; 2 files left out, see the warnings\n"), std::string::npos) << r.out;
  const std::string poses = readFile(dir_ / "o" / "poses.csv");
  EXPECT_EQ(poses.find("franka_image-3.png"), std::string::npos) << poses;
  EXPECT_EQ(poses.find("franka_image-5.png"), std::string::npos) << poses;
  EXPECT_NE(poses.find("franka_image-6.png"), std::string::npos) << poses;
  EXPECT_FALSE(fs::exists(dir_ / "o" / "franka_image-3.png"));
}

}  // namespace
}  // namespace pickcell::testing
