// The uncertainty benchmark (a program, not a test): is the 1 sigma pickcell reports honest?
//
//   pickcell-bench-uncertainty [--seeds N] [--first-seed S] [--family NAME] [--threads N]
//                              [--no-circle-model]
//
// Over N seeds of a scene family the solver was never tuned on (the defaults of sim::SceneConfig
// are the tuning scene; these families change the board, lens, distance, resolution, noise and
// mount), each cell is rendered, detected and calibrated as `pickcell calibrate` would (nominal
// intrinsics refined), and the actual error of the solved camera transform is compared with
// the reported sigma per axis (tx, ty, tz along the parent frame's axes; rx, ry, rz the small
// rotation applied on the left, covariance.hpp). Prints per seed the errors in sigmas, then per
// axis the share within 3 sigma and the RMS of error/sigma (1.0 for an honest sigma), and
// exits 1 when any axis is covered in fewer than 90 % of the seeds.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "sim/synth_cell.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace pickcell::bench {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;

struct Args {
  int seeds = 20;
  int first_seed = 101;
  std::string family = "all";
  int threads = 0;
  bool circle_model = true;  ///< --no-circle-model: leave circle_radius_mm at 0 (for comparison)
};

[[noreturn]] void usageError(const std::string& what) {
  std::fprintf(stderr, "pickcell-bench-uncertainty: error: %s\n", what.c_str());
  std::exit(2);
}

int parseCount(const std::string& flag, const char* text) {
  char* end = nullptr;
  const long value = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || value < 0 || value > 100000) {
    usageError(flag + " expects an integer 0..100000, got '" + text + "'");
  }
  return static_cast<int>(value);
}

Args parseArgs(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--no-circle-model") {
      args.circle_model = false;
      continue;
    }
    if (i + 1 >= argc) usageError("unknown or incomplete option '" + flag + "'");
    const char* value = argv[++i];
    if (flag == "--seeds") {
      args.seeds = std::max(1, parseCount(flag, value));
    } else if (flag == "--first-seed") {
      args.first_seed = parseCount(flag, value);
    } else if (flag == "--threads") {
      args.threads = parseCount(flag, value);
    } else if (flag == "--family") {
      args.family = value;
      if (args.family != "all" && args.family != "compact" && args.family != "eye-in-hand") {
        usageError("--family expects compact, eye-in-hand or all, got '" + args.family + "'");
      }
    } else {
      usageError("unknown option '" + flag + "'");
    }
  }
  return args;
}

// Family "compact": a smaller, closer, more distorted cell with a different board and robot
// than the tuning scene (1280 x 1024, 4 x 11 asymmetric grid of 15 mm, 0.75 m, k1 -0.22).
sim::SceneConfig compactFamily(std::uint64_t seed) {
  sim::SceneConfig config;
  config.seed = seed;
  config.calibration_samples = 50;
  config.validation_samples = 1;
  sim::setImageSize(config, 1280, 1024);
  config.true_camera.distortion = {-0.22, 0.12, -2e-4, 3e-4, 0.0};
  config.true_camera.fx *= 0.92;
  config.true_camera.fy *= 0.92;
  config.nominal_camera.fx = config.nominal_camera.fy = config.true_camera.fx * 1.02;
  config.target.type = vision::TargetType::kCirclesAsymmetric;
  config.target.rows = 11;
  config.target.cols = 4;
  config.target.spacing_mm = 15;
  config.target.diameter_mm = 9;
  config.working_distance_mm = 750;
  config.depth_spread_mm = 120;
  config.max_tilt_deg = 40;
  config.robot_noise_mm = 0.05;
  config.robot_noise_deg = 0.015;
  config.outliers = 2;
  config.render.noise_sigma = 3.0;
  config.render.blur_sigma_px = 0.8;
  return config;
}

// Family "eye-in-hand": the camera on the flange, a chessboard-free symmetric grid on the table.
sim::SceneConfig eyeInHandFamily(std::uint64_t seed) {
  sim::SceneConfig config;
  config.seed = seed;
  config.mount = geometry::Mount::kEyeInHand;
  config.calibration_samples = 40;
  config.validation_samples = 1;
  sim::setImageSize(config, 1440, 1080);
  config.true_camera.distortion = {-0.05, 0.02, 1e-4, 0.0, 0.0};
  config.target.type = vision::TargetType::kCirclesSymmetric;
  config.target.rows = 7;
  config.target.cols = 9;
  config.target.spacing_mm = 25;
  config.target.diameter_mm = 14;
  config.working_distance_mm = 600;
  config.depth_spread_mm = 150;
  config.max_tilt_deg = 30;
  config.max_rotation_deg = 25;  // symmetric grid: keep its x axis near image right
  config.robot_noise_mm = 0.08;
  config.robot_noise_deg = 0.02;
  config.outliers = 1;
  return config;
}

/// The actual error of `estimate` against `truth` in covariance.hpp's axes: translation
/// (mm, parent frame) and the left rotation vector (deg), R_true = exp([r]x) R_estimate.
Vector6 poseError(const geometry::Transform& estimate, const geometry::Transform& truth) {
  Vector6 e;
  e.head<3>() = truth.translation() - estimate.translation();
  const Eigen::Vector3d r =
      geometry::rotationVector(truth.linear() * estimate.linear().transpose());
  for (int k = 0; k < 3; ++k) e(3 + k) = geometry::radToDeg(r(k));
  return e;
}

struct SeedResult {
  bool ok = false;
  std::string status;
  Vector6 error = Vector6::Zero();
  Vector6 sigma = Vector6::Zero();
  int used = 0;
  int outliers = 0;
};

SeedResult runSeed(const sim::SceneConfig& config, int threads, bool circle_model) {
  const sim::SyntheticCell cell = sim::generateCell(config);
  const std::vector<vision::Detection> detections =
      sim::renderAndDetect(sim::CellRenderer(cell), cell.calibration, config.target, threads);
  std::vector<calibration::Sample> samples;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    if (!detections[i].found) continue;
    calibration::Sample s;
    s.name = cell.calibration[i].image;
    s.base_T_flange = cell.calibration[i].base_T_flange_recorded;
    s.image_points = detections[i].image_points;
    s.object_indices = detections[i].object_indices;
    samples.push_back(std::move(s));
  }
  calibration::Options options;
  options.mount = config.mount;
  options.intrinsics_mode = calibration::IntrinsicsMode::kRefine;
  options.initial_intrinsics = config.nominal_camera;
  options.threads = threads;
  if (circle_model) {
    options.circle_radius_mm = vision::featureRadiusMm(config.target);
  }
  const calibration::Result result =
      calibration::calibrate(vision::objectPoints(config.target), samples, options);
  SeedResult out;
  out.status = std::string(calibration::statusName(result.status));
  out.ok = result.status == calibration::Status::kSuccess && result.camera_covariance.available;
  out.used = result.samples_used;
  out.outliers = result.outliers;
  if (!out.ok) return out;
  out.error = poseError(result.robot_T_camera, cell.robot_T_camera);
  out.sigma = result.camera_covariance.sigma;
  return out;
}

constexpr std::array<const char*, 6> kAxes{"tx", "ty", "tz", "rx", "ry", "rz"};

/// Prints the family's table and coverage; returns whether every axis is covered >= 90 %.
bool runFamily(const std::string& name, const Args& args) {
  std::printf("\nfamily %s: seeds %d..%d, camera transform error / reported sigma\n", name.c_str(),
              args.first_seed, args.first_seed + args.seeds - 1);
  std::printf("| seed | used | outl |");
  for (const char* axis : kAxes) std::printf(" %6s |", axis);
  std::printf(" sigma mm | sigma deg |\n");
  std::array<int, 6> covered{};
  std::array<double, 6> sum_squares{};
  int solved = 0;
  for (int k = 0; k < args.seeds; ++k) {
    const auto seed = static_cast<std::uint64_t>(args.first_seed + k);
    const sim::SceneConfig config = name == "compact" ? compactFamily(seed) : eyeInHandFamily(seed);
    const SeedResult r = runSeed(config, args.threads, args.circle_model);
    std::printf("| %4llu | %4d | %4d |", static_cast<unsigned long long>(seed), r.used, r.outliers);
    if (!r.ok) {
      std::printf(" not solved: %s\n", r.status.c_str());
      continue;
    }
    ++solved;
    for (int a = 0; a < 6; ++a) {
      const double z = r.error(a) / r.sigma(a);
      std::printf(" %6.2f |", z);
      if (std::abs(z) <= 3.0) ++covered[static_cast<std::size_t>(a)];
      sum_squares[static_cast<std::size_t>(a)] += z * z;
    }
    std::printf(" %8.4f | %9.5f |\n", r.sigma.head<3>().norm(), r.sigma.tail<3>().norm());
    std::fflush(stdout);
  }
  bool pass = solved == args.seeds;
  std::printf("within 3 sigma (target >= 90 %% per axis), RMS of error/sigma (honest: ~1):\n");
  for (std::size_t a = 0; a < 6; ++a) {
    const double share = solved > 0 ? 100.0 * covered[a] / solved : 0.0;
    const double rms = solved > 0 ? std::sqrt(sum_squares[a] / solved) : 0.0;
    std::printf("  %s: %5.1f %%  rms %.2f\n", kAxes[a], share, rms);
    pass = pass && share >= 90.0;
  }
  std::printf("family %s: %s\n", name.c_str(), pass ? "met" : "NOT MET");
  return pass;
}

}  // namespace
}  // namespace pickcell::bench

int main(int argc, char** argv) {
  using namespace pickcell::bench;
  const Args args = parseArgs(argc, argv);
  bool pass = true;
  for (const std::string family : {"compact", "eye-in-hand"}) {
    if (args.family == "all" || args.family == family) pass = runFamily(family, args) && pass;
  }
  return pass ? 0 : 1;
}
