// The real binary on the images users have and on the detections file: a rendered set stored as
// 12-bit-in-16 PNG and as float TIFF calibrates like the 8-bit one, with nothing from the codec
// libraries on stderr; a damaged image is one clear error; a second calibrate reuses the
// detections (counted, faster), a changed image or target.yaml is detected again; a set that
// loses many views says so in the summary.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "geometry/pose_convention.hpp"
#include "sim/synth_cell.hpp"
#include "support/run_pickcell.hpp"

namespace pickcell::testing {
namespace {

namespace fs = std::filesystem;
using geometry::Transform;

Transform cameraPose(const std::string& calibration_json) {
  const YAML::Node doc = YAML::Load(calibration_json);
  std::vector<double> m;
  for (const auto& v : doc["base_T_camera"]["matrix"]) m.push_back(v.as<double>());
  return geometry::fromValues(geometry::PoseConvention::kMatrix, m);
}

// A rendered eye-to-hand calibration set, 640 x 480, no planted outliers.
sim::SyntheticCell writeSet(const fs::path& out, int samples) {
  sim::SceneConfig config;
  config.calibration_samples = samples;
  config.validation_samples = 0;
  config.outliers = 0;
  config.seed = 17;
  sim::setImageSize(config, 640, 480);
  const sim::SyntheticCell cell = sim::generateCell(config);
  sim::writeDataset(cell, out);
  return cell;
}

// Rewrites every image of `set` through `convert`, renaming .png to `extension` in poses.csv.
void convertImages(const fs::path& set, const std::string& extension,
                   const std::function<cv::Mat(const cv::Mat&)>& convert) {
  std::string poses = readFile(set / "poses.csv");
  for (const auto& entry : fs::directory_iterator(set / "images")) {
    const cv::Mat gray = cv::imread(entry.path().string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(gray.type(), CV_8UC1);
    fs::path out = entry.path();
    out.replace_extension(extension);
    ASSERT_TRUE(cv::imwrite(out.string(), convert(gray)));
    if (out != entry.path()) fs::remove(entry.path());
  }
  for (std::size_t at = poses.find(".png"); at != std::string::npos;
       at = poses.find(".png", at + extension.size())) {
    poses.replace(at, 4, extension);
  }
  std::ofstream(set / "poses.csv") << poses;
}

void expectQuietCodecs(const std::string& err) {
  for (const char* noise : {"libpng", "TIFF", "WARN", "imread", "imdecode", "JPEG", "OpenCV"}) {
    EXPECT_EQ(err.find(noise), std::string::npos) << noise << " in:\n" << err;
  }
}

TEST(Images, SixteenBitAndFloatCalibrateLikeEightBit) {
  TempDir dir;
  writeSet(dir / "8", 12);
  fs::copy(dir / "8", dir / "16", fs::copy_options::recursive);
  fs::copy(dir / "8", dir / "f", fs::copy_options::recursive);
  const RunResult eight = runPickcell({"calibrate", (dir / "8/calibration").string(), "--json"});
  ASSERT_EQ(eight.exit_code, 0) << eight.err;

  convertImages(dir / "16/calibration", ".png", [](const cv::Mat& g) {
    cv::Mat m;
    g.convertTo(m, CV_16U, 16, 8);  // 12 significant bits
    return m;
  });
  convertImages(dir / "f/calibration", ".tif", [](const cv::Mat& g) {
    cv::Mat m;
    g.convertTo(m, CV_32F, 1.0 / 255, -0.5);
    m.at<float>(0, 0) = std::numeric_limits<float>::quiet_NaN();
    return m;
  });
  for (const char* kind : {"16", "f"}) {
    const RunResult r = runPickcell({"calibrate", (dir / kind / "calibration").string(), "--json"});
    ASSERT_EQ(r.exit_code, 0) << kind << ": " << r.err;
    expectQuietCodecs(r.err);
    const Transform a = cameraPose(eight.out);
    const Transform b = cameraPose(r.out);
    const double mm = geometry::translationDistance(a, b);
    std::printf("[ report ] %s images: base_T_camera within %.4f mm, %.5f deg of the 8-bit run\n",
                kind, mm, geometry::rotationAngleDeg(a, b));
    EXPECT_LT(mm, 0.2) << kind;
    EXPECT_EQ(YAML::Load(r.out)["counts"]["detected"].as<int>(), 12) << kind;
  }
}

TEST(Images, ADamagedImageIsOneClearError) {
  TempDir dir;
  writeSet(dir.path(), 4);
  const fs::path image = dir / "calibration/images/0003.png";
  const std::string bytes = readFile(image);
  std::ofstream(image, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  const RunResult r = runPickcell({"calibrate", (dir / "calibration").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("poses.csv:4: key 'image': cannot read image"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not a readable image (PNG, BMP, TIFF, JPEG"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("truncated PNG"), std::string::npos) << r.err;
  // Our message names the formats; libpng's own "Read Error" line must not be there.
  EXPECT_EQ(r.err.find("libpng"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("imread"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

double secondsOf(const std::function<RunResult()>& f, RunResult* out) {
  const auto start = std::chrono::steady_clock::now();
  *out = f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

TEST(Images, DetectionsAreReusedUntilTheImageOrTargetChanges) {
  TempDir dir;
  writeSet(dir.path(), 16);
  const std::string set = (dir / "calibration").string();
  const fs::path detections = dir / "calibration/calibration.detections.json";
  RunResult first, second;
  const double t1 = secondsOf([&] { return runPickcell({"calibrate", set, "--json"}); }, &first);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  ASSERT_TRUE(fs::exists(detections));
  EXPECT_EQ(first.err.find("reused"), std::string::npos) << first.err;
  const double t2 = secondsOf([&] { return runPickcell({"calibrate", set, "--json"}); }, &second);
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.err.find("reused 16 of 16 detections"), std::string::npos) << second.err;
  // The very same points; the multithreaded solve may differ in the last bits.
  const double rms1 = YAML::Load(first.out)["rms_px"].as<double>();
  EXPECT_NEAR(YAML::Load(second.out)["rms_px"].as<double>(), rms1, 1e-9 * rms1);
  std::printf("[ report ] calibrate 16 images at 640 x 480: %.2f s detecting, %.2f s reusing\n",
              t1, t2);

  // Other solver options, leave-one-out and detect reuse them too.
  const RunResult estimate = runPickcell({"calibrate", set, "--intrinsics", "estimate"});
  EXPECT_NE(estimate.err.find("reused 16 of 16"), std::string::npos) << estimate.err;
  const RunResult loo = runPickcell({"verify", set, "--leave-one-out", "--json"});
  EXPECT_EQ(loo.exit_code, 0) << loo.err;
  EXPECT_NE(loo.err.find("reused 16 of 16"), std::string::npos) << loo.err;

  // New bytes in one image: that one is detected again.
  const fs::path image = dir / "calibration/images/0005.png";
  cv::Mat pixels = cv::imread(image.string(), cv::IMREAD_UNCHANGED);
  pixels.at<std::uint8_t>(1, 1) ^= 1;
  ASSERT_TRUE(cv::imwrite(image.string(), pixels));
  const RunResult touched = runPickcell({"calibrate", set});
  EXPECT_NE(touched.err.find("reused 15 of 16 detections"), std::string::npos) << touched.err;
  EXPECT_NE(touched.err.find("detected 1 afresh"), std::string::npos) << touched.err;

  // Another target.yaml: everything again.
  std::ofstream(dir / "calibration/target.yaml", std::ios::app) << "# edited\n";
  const RunResult target = runPickcell({"calibrate", set});
  EXPECT_NE(target.err.find("note: target.yaml changed since " + detections.string() +
                            " was written: detecting afresh"),
            std::string::npos)
      << target.err;
  EXPECT_EQ(target.err.find("warning"), std::string::npos) << target.err;
  EXPECT_NE(target.err.find("reused 0 of 16"), std::string::npos) << target.err;

  // A damaged file is never trusted.
  std::ofstream(detections) << "{\"format\": \"pickcell-detections-1\", \"images\": [";
  const RunResult corrupt = runPickcell({"calibrate", set});
  EXPECT_EQ(corrupt.exit_code, 0) << corrupt.err;
  EXPECT_NE(corrupt.err.find("warning: ignoring " + detections.string()), std::string::npos)
      << corrupt.err;
  EXPECT_NE(corrupt.err.find("reused 0 of 16"), std::string::npos) << corrupt.err;
}

TEST(Images, ManyLostViewsAreInTheSummary) {
  TempDir dir;
  writeSet(dir.path(), 10);
  // Four of ten images blank: 40 % lost.
  for (const char* name : {"0002.png", "0004.png", "0006.png", "0008.png"}) {
    cv::imwrite((dir / "calibration/images" / name).string(),
                cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  }
  const RunResult r = runPickcell({"calibrate", (dir / "calibration").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("NOT USED         4 of 10 images (40 %) were not detected; the result "
                       "rests on the other 6:"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("   4 x target not found"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace pickcell::testing
