// The calibration benchmark (a program, not a test): on synthetic cells with known truth, the
// same detections go to pickcell and to OpenCV 4.6's seven hand-eye methods, and the table shows
// each one's error of base_T_camera against the truth and its verify errors on a validation set.
//
//   pickcell-bench-calibration [--seeds N] [--samples N] [--validation N] [--width W --height H]
//
// Defaults are the target scenario: 168 samples, 20 validation samples, 1920x1200,
// nominal intrinsics only, robot noise 0.1 mm / 0.02 deg, 3 gross outliers, 5 seeds.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>  // before OpenCV's Eigen bridge, which needs it
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "calibration/handeye.hpp"
#include "calibration/verify.hpp"
#include "opencv_handeye.hpp"
#include "sim/synth_cell.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace pickcell::bench {
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

struct Args {
  int seeds = 5;
  int samples = 168;
  int validation = 20;
  int width = 1920;
  int height = 1200;
};

int parsePositive(const char* flag, const char* text) {
  char* end = nullptr;
  const long value = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || value <= 0 || value > 100000) {
    std::fprintf(stderr,
                 "pickcell-bench-calibration: error: %s expects a positive integer, got '%s'\n",
                 flag, text);
    std::exit(2);
  }
  return static_cast<int>(value);
}

Args parseArgs(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) {
      std::fprintf(stderr, "pickcell-bench-calibration: error: unknown or incomplete option '%s'\n",
                   flag.c_str());
      std::exit(2);
    }
    const char* value = argv[++i];
    if (flag == "--seeds") {
      args.seeds = parsePositive("--seeds", value);
    } else if (flag == "--samples") {
      args.samples = parsePositive("--samples", value);
    } else if (flag == "--validation") {
      args.validation = parsePositive("--validation", value);
    } else if (flag == "--width") {
      args.width = parsePositive("--width", value);
    } else if (flag == "--height") {
      args.height = parsePositive("--height", value);
    } else {
      std::fprintf(stderr, "pickcell-bench-calibration: error: unknown option '%s'\n",
                   flag.c_str());
      std::exit(2);
    }
  }
  return args;
}

struct Row {
  std::string method;
  double camera_mm = 0;
  double camera_deg = 0;
  double max_position_mm = 0;
  double max_rotation_deg = 0;
  double rms_position_mm = 0;
  double solve_seconds = 0;
  double cpu_seconds = -1;  ///< -1: not measured
  int outliers = -1;        ///< -1: the method has no outlier detection
  bool ok = true;
};

Row verifyRow(const std::string& name, const sim::SyntheticCell& cell,
              const vision::CameraIntrinsics& camera, const geometry::Transform& base_T_camera,
              const geometry::Transform& flange_T_target,
              const std::vector<vision::Detection>& validation,
              const std::vector<Eigen::Vector3d>& object_points) {
  Row row;
  row.method = name;
  row.camera_mm = geometry::translationDistance(base_T_camera, cell.robot_T_camera);
  row.camera_deg = geometry::rotationAngleDeg(base_T_camera, cell.robot_T_camera);
  std::vector<calibration::PoseError> errors;
  for (std::size_t i = 0; i < validation.size(); ++i) {
    if (!validation[i].found) continue;
    const vision::PnpResult pnp = vision::estimatePose(camera, object_points, validation[i],
                                                       vision::featureRadiusMm(cell.config.target));
    if (!pnp.ok) continue;
    const geometry::Transform predicted = calibration::predictBaseTFlange(
        geometry::Mount::kEyeToHand, base_T_camera, flange_T_target, pnp.camera_T_target);
    errors.push_back(calibration::poseError(cell.validation[i].base_T_flange_recorded, predicted));
  }
  const calibration::ErrorStats stats = calibration::summarise(errors);
  row.max_position_mm = stats.max_abs.position_mm;
  row.max_rotation_deg = stats.max_abs.rotation_deg;
  row.rms_position_mm = stats.rms.position_mm;
  row.ok = stats.count > 0;
  return row;
}

struct SeedOutcome {
  std::vector<Row> rows;
  bool pass = true;
  std::vector<std::string> failures;
};

SeedOutcome runSeed(const Args& args, std::uint64_t seed, double* images_per_second) {
  sim::SceneConfig config;
  config.seed = seed;
  config.calibration_samples = args.samples;
  config.validation_samples = args.validation;
  if (args.width != 1920 || args.height != 1200)
    sim::setImageSize(config, args.width, args.height);
  const sim::SyntheticCell cell = sim::generateCell(config);
  const sim::CellRenderer renderer(cell);
  const std::vector<Eigen::Vector3d> object_points = vision::objectPoints(config.target);

  double detect_seconds = 0;
  const auto detections =
      sim::renderAndDetect(renderer, cell.calibration, config.target, 0, &detect_seconds);
  double validation_seconds = 0;
  const auto validation =
      sim::renderAndDetect(renderer, cell.validation, config.target, 0, &validation_seconds);
  const double images = static_cast<double>(cell.calibration.size() + cell.validation.size());
  *images_per_second = images / (detect_seconds + validation_seconds) *
                       std::max(1u, std::thread::hardware_concurrency());

  std::vector<calibration::Sample> samples;
  std::vector<calibration::Sample> inliers;
  std::vector<int> sample_index;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    if (!detections[i].found) continue;
    calibration::Sample s;
    s.name = cell.calibration[i].image;
    s.base_T_flange = cell.calibration[i].base_T_flange_recorded;
    s.image_points = detections[i].image_points;
    s.object_indices = detections[i].object_indices;
    samples.push_back(s);
    sample_index.push_back(static_cast<int>(i));
    if (!cell.calibration[i].outlier) inliers.push_back(s);
  }

  SeedOutcome out;
  auto runPickcell = [&](const std::string& name, calibration::Options options,
                         const std::vector<calibration::Sample>& input) {
    const calibration::Result result = calibration::calibrate(object_points, input, options);
    Row row = verifyRow(name, cell, result.camera, result.robot_T_camera, result.robot_T_target,
                        validation, object_points);
    row.solve_seconds = result.solve_seconds;
    row.cpu_seconds = result.cpu_seconds;
    row.outliers = result.outliers;
    row.ok = row.ok && result.status == calibration::Status::kSuccess;
    out.rows.push_back(row);
    return row;
  };

  calibration::Options ours;
  ours.intrinsics_mode = calibration::IntrinsicsMode::kRefine;
  ours.initial_intrinsics = config.nominal_camera;
  ours.circle_radius_mm = vision::featureRadiusMm(config.target);
  const Row pickcell = runPickcell("pickcell", ours, samples);

  calibration::Options exact = ours;
  exact.robot_sigma_mm = 0;
  exact.robot_sigma_deg = 0;
  exact.estimate_robot_sigma = false;
  runPickcell("pickcell, poses taken as exact", exact, samples);

  calibration::Options oracle;
  oracle.intrinsics_mode = calibration::IntrinsicsMode::kFixed;
  oracle.initial_intrinsics = config.true_camera;
  oracle.circle_radius_mm = ours.circle_radius_mm;
  const Row oracle_row = runPickcell("oracle (true intrinsics, inliers only)", oracle, inliers);

  // OpenCV's pipeline: intrinsics and per-view poses from calibrateCamera on the same views.
  std::vector<std::vector<cv::Point3f>> cv_object;
  std::vector<std::vector<cv::Point2f>> cv_image;
  for (const auto& s : samples) {
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> p;
    for (std::size_t k = 0; k < s.image_points.size(); ++k) {
      const Eigen::Vector3d& q = object_points[static_cast<std::size_t>(s.object_indices[k])];
      o.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()),
                     static_cast<float>(q.z()));
      p.emplace_back(static_cast<float>(s.image_points[k].x()),
                     static_cast<float>(s.image_points[k].y()));
    }
    cv_object.push_back(o);
    cv_image.push_back(p);
  }
  cv::Mat k;
  cv::Mat dist;
  std::vector<cv::Mat> rvecs;
  std::vector<cv::Mat> tvecs;
  const auto cv_start = Clock::now();
  cv::calibrateCamera(cv_object, cv_image,
                      cv::Size(config.true_camera.width, config.true_camera.height), k, dist, rvecs,
                      tvecs);
  const double calibrate_camera_seconds = secondsSince(cv_start);
  vision::CameraIntrinsics cv_camera = config.nominal_camera;
  cv_camera.fx = k.at<double>(0, 0);
  cv_camera.fy = k.at<double>(1, 1);
  cv_camera.cx = k.at<double>(0, 2);
  cv_camera.cy = k.at<double>(1, 2);
  for (int d = 0; d < 5; ++d)
    cv_camera.distortion[static_cast<std::size_t>(d)] = dist.at<double>(0, d);
  std::vector<geometry::Transform> base_T_flange;
  std::vector<geometry::Transform> camera_T_target;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    base_T_flange.push_back(samples[i].base_T_flange);
    cv::Mat r;
    cv::Rodrigues(rvecs[i], r);
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
    cv::cv2eigen(r, rotation);
    cv::cv2eigen(tvecs[i], translation);
    camera_T_target.push_back(geometry::makeTransform(rotation, translation));
  }
  double best_position = 1e300;
  double best_rotation = 1e300;
  for (OpenCvMethod method : allOpenCvMethods()) {
    const auto start = Clock::now();
    const OpenCvHandEye he = calibrateWithOpenCv(method, base_T_flange, camera_T_target);
    Row row = verifyRow(openCvMethodName(method), cell, cv_camera, he.base_T_camera,
                        he.flange_T_target, validation, object_points);
    row.solve_seconds = secondsSince(start) + calibrate_camera_seconds;
    out.rows.push_back(row);
    if (row.ok) {
      best_position = std::min(best_position, row.max_position_mm);
      best_rotation = std::min(best_rotation, row.max_rotation_deg);
    }
  }

  auto require = [&](bool condition, const std::string& what) {
    if (!condition) {
      out.pass = false;
      out.failures.push_back(what);
    }
  };
  require(pickcell.ok, "pickcell calibrated and verified");
  require(pickcell.max_position_mm <= 0.3, "max position error <= 0.3 mm");
  require(pickcell.max_rotation_deg <= 0.03, "max rotation error <= 0.03 deg");
  require(pickcell.max_position_mm <= 0.25 * best_position,
          "max position error <= 1/4 of the best OpenCV method's");
  require(pickcell.max_rotation_deg <= 0.25 * best_rotation,
          "max rotation error <= 1/4 of the best OpenCV method's");
  require(pickcell.max_position_mm <= 1.5 * oracle_row.max_position_mm,
          "max position error within 1.5x of the oracle's");
  require(pickcell.max_rotation_deg <= 1.5 * oracle_row.max_rotation_deg,
          "max rotation error within 1.5x of the oracle's");
  require(pickcell.solve_seconds < 1.0, "solve time after detection < 1 s");
  require(pickcell.outliers == static_cast<int>(cell.outlier_indices.size()),
          "exactly the planted outliers flagged");
  return out;
}

void printTable(std::uint64_t seed, const SeedOutcome& outcome) {
  std::printf("\nseed %llu\n", static_cast<unsigned long long>(seed));
  std::printf("| %-40s | %9s | %9s | %10s | %10s | %10s | %8s | %8s | %8s |\n", "method", "cam mm",
              "cam deg", "max pos mm", "max rot deg", "rms pos mm", "solve s", "cpu s", "outliers");
  std::printf("|%s|%s|%s|%s|%s|%s|%s|%s|%s|\n", std::string(42, '-').c_str(),
              std::string(11, '-').c_str(), std::string(11, '-').c_str(),
              std::string(12, '-').c_str(), std::string(12, '-').c_str(),
              std::string(12, '-').c_str(), std::string(10, '-').c_str(),
              std::string(10, '-').c_str(), std::string(10, '-').c_str());
  for (const Row& r : outcome.rows) {
    const std::string outliers = r.outliers < 0 ? "-" : std::to_string(r.outliers);
    char cpu[32] = "-";
    if (r.cpu_seconds >= 0) std::snprintf(cpu, sizeof cpu, "%.3f", r.cpu_seconds);
    std::printf("| %-40s | %9.4f | %9.5f | %10.4f | %10.5f | %10.4f | %8.3f | %8s | %8s |%s\n",
                r.method.c_str(), r.camera_mm, r.camera_deg, r.max_position_mm, r.max_rotation_deg,
                r.rms_position_mm, r.solve_seconds, cpu, outliers.c_str(), r.ok ? "" : " (failed)");
  }
  std::printf("solve s: wall-clock; cpu s: CPU time of the process during calibrate()\n");
  std::printf("targets: %s\n", outcome.pass ? "all met" : "NOT MET");
  for (const auto& f : outcome.failures) std::printf("  not met: %s\n", f.c_str());
}

}  // namespace
}  // namespace pickcell::bench

int main(int argc, char** argv) {
  using namespace pickcell::bench;
  const Args args = parseArgs(argc, argv);
  std::printf("pickcell calibration benchmark: %d samples + %d validation, %dx%d, %d seed(s)\n",
              args.samples, args.validation, args.width, args.height, args.seeds);
  std::printf(
      "cam mm / cam deg: error of base_T_camera against the truth; max/rms pos, max rot: "
      "verify on the validation set (recorded poses exact)\n");
  bool all = true;
  for (int s = 1; s <= args.seeds; ++s) {
    double images_per_second = 0;
    const SeedOutcome outcome = runSeed(args, static_cast<std::uint64_t>(s), &images_per_second);
    printTable(static_cast<std::uint64_t>(s), outcome);
    std::printf("detection throughput: %.1f images/s on %u threads\n", images_per_second,
                std::max(1u, std::thread::hardware_concurrency()));
    std::fflush(stdout);  // one seed takes about a minute: show each table as it is done
    all = all && outcome.pass;
  }
  std::printf("\nall seeds: %s\n", all ? "targets met" : "targets NOT met");
  return all ? 0 : 1;
}
