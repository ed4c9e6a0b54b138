// calibrate(): the pipeline of handeye.hpp, one function per step (numbered as there), over the
// bundle (solver_bundle.cpp), its start values (solver_views.cpp, closed_form.cpp) and the
// flagging and noise levels (solver_noise.cpp).
#include "calibration/handeye.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <ctime>
#include <numeric>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "calibration/closed_form.hpp"
#include "calibration/cost_functions.hpp"
#include "calibration/solver_internal.hpp"

namespace pickcell::calibration {
namespace {

using internal::Bundle;
using internal::Flagging;
using internal::NoiseModel;
using internal::View;

constexpr int kMinPoints = 4;
constexpr int kMinSamples = 3;
constexpr int kMinSamplesEstimate = 6;
/// Below this many inlier samples the noise levels are not estimated (too little redundancy).
constexpr int kMinSamplesForNoiseEstimate = 5;
/// At most this many solves to let the estimated noise levels settle.
constexpr int kMaxNoiseRounds = 6;
/// At most this many rounds of re-solving on the inliers and re-flagging.
constexpr int kMaxInlierRounds = 4;
// Solves that only feed the outlier flagging need not be polished.
constexpr double kFlaggingTolerance = 1e-4;
constexpr double kTolerance = 1e-10;

/// A total order on samples by content, so that the processing order (and with it every
/// floating-point sum) does not depend on the order the caller passed them in.
bool sampleLess(const Sample& a, const Sample& b) {
  if (a.name != b.name) return a.name < b.name;
  const Eigen::Matrix4d& ma = a.base_T_flange.matrix();
  const Eigen::Matrix4d& mb = b.base_T_flange.matrix();
  for (int k = 0; k < 16; ++k) {
    if (ma.data()[k] != mb.data()[k]) return ma.data()[k] < mb.data()[k];
  }
  if (a.image_points.size() != b.image_points.size()) {
    return a.image_points.size() < b.image_points.size();
  }
  for (std::size_t k = 0; k < a.image_points.size(); ++k) {
    if (a.image_points[k].x() != b.image_points[k].x()) {
      return a.image_points[k].x() < b.image_points[k].x();
    }
    if (a.image_points[k].y() != b.image_points[k].y()) {
      return a.image_points[k].y() < b.image_points[k].y();
    }
  }
  return a.object_indices < b.object_indices;
}

/// Checks one sample; fills the view or returns why it cannot be used.
std::string buildView(const std::vector<Eigen::Vector3d>& object_points, const Sample& sample,
                      View* view) {
  if (sample.image_points.size() != sample.object_indices.size()) {
    return "image_points and object_indices differ in size";
  }
  if (static_cast<int>(sample.image_points.size()) < kMinPoints) {
    return "only " + std::to_string(sample.image_points.size()) + " points (need " +
           std::to_string(kMinPoints) + ")";
  }
  if (!sample.base_T_flange.matrix().allFinite()) return "robot pose is not finite";
  view->name = sample.name;
  view->base_T_flange = sample.base_T_flange;
  for (std::size_t k = 0; k < sample.image_points.size(); ++k) {
    const int index = sample.object_indices[k];
    if (index < 0 || index >= static_cast<int>(object_points.size())) {
      return "object index " + std::to_string(index) + " out of range";
    }
    if (!sample.image_points[k].allFinite()) return "image point is not finite";
    view->object_points.push_back(object_points[static_cast<std::size_t>(index)]);
    view->image_points.push_back(sample.image_points[k]);
  }
  return {};
}

int countTrue(const std::vector<char>& v) {
  return static_cast<int>(std::count(v.begin(), v.end(), char{1}));
}

std::vector<char> unflagged(const Flagging& flagging) {
  std::vector<char> keep(flagging.outlier.size());
  for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = !flagging.outlier[i];
  return keep;
}

/// The bundle with the settings of its next solve; counts the iterations of all solves.
struct BundleSolver {
  Bundle& bundle;
  Bundle::Settings settings;
  int iterations = 0;

  internal::SolveInfo run(const std::vector<char>& set) {
    internal::SolveInfo info = bundle.solve(set, settings);
    iterations += info.iterations;
    return info;
  }
  /// The pose error each view outside `set` implies by its pixels alone.
  void resolveExcluded(const std::vector<char>& set) {
    for (int i = 0; i < bundle.size(); ++i) {
      if (!set[static_cast<std::size_t>(i)]) bundle.solveCorrection(i, settings);
    }
  }
};

/// Wall-clock and CPU time at construction.
struct Clocks {
  std::chrono::steady_clock::time_point wall = std::chrono::steady_clock::now();
  std::clock_t cpu = std::clock();
};

Result blankResult(const std::vector<Sample>& samples, Mount mount) {
  Result result;
  result.mount = mount;
  result.samples_total = static_cast<int>(samples.size());
  result.samples.resize(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) result.samples[i].name = samples[i].name;
  return result;
}

Result finished(Result result, Status status, std::string message, const Clocks& started) {
  result.status = status;
  result.message = std::move(message);
  result.solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started.wall).count();
  result.cpu_seconds = static_cast<double>(std::clock() - started.cpu) / CLOCKS_PER_SEC;
  return result;
}

/// Why the options cannot be used; empty when they can.
std::string optionsProblem(const Options& options) {
  const auto& nominal = options.initial_intrinsics;
  if (options.intrinsics_mode != IntrinsicsMode::kEstimate &&
      (nominal.fx <= 0 || nominal.fy <= 0 || nominal.width <= 0 || nominal.height <= 0)) {
    return "initial_intrinsics must have positive fx, fy, width and height";
  }
  if (!(options.pixel_sigma > 0) || options.robot_sigma_mm < 0 || options.robot_sigma_deg < 0 ||
      !(options.outlier_sigma > 0)) {
    return "pixel_sigma and outlier_sigma must be positive, robot sigmas non-negative";
  }
  if (!(options.circle_radius_mm >= 0) || !std::isfinite(options.circle_radius_mm)) {
    return "circle_radius_mm must be >= 0 and finite";
  }
  return {};
}

int samplesNeeded(const Options& options) {
  return options.intrinsics_mode == IntrinsicsMode::kEstimate ? kMinSamplesEstimate : kMinSamples;
}

/// Step 1: the usable samples as views, in a canonical order; the others are marked unused, with
/// the reason, in `reports` (input order).
std::vector<View> usableViews(const std::vector<Eigen::Vector3d>& object_points,
                              const std::vector<Sample>& samples,
                              std::vector<SampleReport>* reports) {
  std::vector<int> order(samples.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return sampleLess(samples[static_cast<std::size_t>(a)], samples[static_cast<std::size_t>(b)]);
  });
  std::vector<View> views;
  for (int index : order) {
    View view;
    view.input_index = index;
    const std::string problem =
        buildView(object_points, samples[static_cast<std::size_t>(index)], &view);
    if (!problem.empty()) {
      (*reports)[static_cast<std::size_t>(index)].used = false;
      (*reports)[static_cast<std::size_t>(index)].note = problem;
      continue;
    }
    views.push_back(std::move(view));
  }
  return views;
}

std::string tooFewUsable(std::size_t usable, std::size_t total, int needed,
                         const Options& options) {
  std::ostringstream msg;
  msg << usable << " usable samples of " << total << ", need at least " << needed
      << (options.intrinsics_mode == IntrinsicsMode::kEstimate ? " to estimate intrinsics" : "")
      << " (each with >= " << kMinPoints << " points)";
  return msg.str();
}

std::vector<geometry::Transform> recordedPoses(const std::vector<View>& views) {
  std::vector<geometry::Transform> recorded;
  recorded.reserve(views.size());
  for (const auto& v : views) recorded.push_back(v.base_T_flange);
  return recorded;
}

struct Start {
  bool ok = false;
  std::string failure;
  vision::CameraIntrinsics camera;  ///< estimated, or the given ones
  ClosedForm hand_eye;
};

/// Steps 2 and 3: the intrinsics (given, or Zhang's from the views) and each view's PnP pose,
/// then the closed-form hand-eye start with its consistency check.
Start startValues(const Options& options, std::vector<View>* views) {
  Start start;
  start.camera = options.initial_intrinsics;
  if (options.intrinsics_mode == IntrinsicsMode::kEstimate) {
    if (!internal::estimateIntrinsics(options.initial_intrinsics, options.refine_k3, views,
                                      &start.camera, &start.failure)) {
      return start;
    }
  } else if (!internal::estimateViewPoses(start.camera, views, &start.failure)) {
    return start;
  }
  std::vector<geometry::Transform> camera_T_target;
  for (const auto& v : *views) camera_T_target.push_back(v.camera_T_target);
  start.hand_eye = robustClosedFormHandEye(options.mount, recordedPoses(*views), camera_T_target);
  start.ok = start.hand_eye.ok;
  if (!start.ok) start.failure = start.hand_eye.failure;
  return start;
}

Bundle::Settings bundleSettings(const Options& options) {
  Bundle::Settings settings;
  settings.noise = {options.pixel_sigma, options.robot_sigma_mm,
                    geometry::degToRad(options.robot_sigma_deg)};
  settings.intrinsics_free = options.intrinsics_mode != IntrinsicsMode::kFixed;
  settings.refine_k3 = options.refine_k3;
  settings.threads = options.threads > 0
                         ? options.threads
                         : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  settings.max_iterations = options.max_iterations;
  settings.function_tolerance = kTolerance;
  // Levenberg-Marquardt's default start (a 1e4 trust region) damps the first steps so much that
  // the steps then grow by 3x per iteration for many iterations; every solve here starts near
  // enough to its optimum (closed form, then warm starts) for full Gauss-Newton steps, and a
  // rejected step shrinks the region anyway.
  settings.initial_trust_region_radius = 1e10;
  settings.cancel = options.cancel;
  return settings;
}

/// Step 5: a plain solve without the samples the closed form found inconsistent, to bring
/// everything (intrinsics included) near the solution; then all samples with robust losses, so
/// that grossly wrong poses lose their pull and show as large corrections, which are flagged.
/// Returns the samples not flagged; with noise estimation on, the noise levels become robust
/// estimates from the corrections.
std::vector<char> rejectOutliers(BundleSolver* solver, const std::vector<int>& inconsistent,
                                 const Options& options, int needed) {
  const int n = solver->bundle.size();
  const std::vector<char> all(static_cast<std::size_t>(n), 1);
  solver->settings.function_tolerance = kFlaggingTolerance;
  std::vector<char> consistent = all;
  for (int i : inconsistent) consistent[static_cast<std::size_t>(i)] = 0;
  if (countTrue(consistent) >= needed && !inconsistent.empty()) {
    solver->run(consistent);
    solver->resolveExcluded(consistent);
  }
  solver->settings.robust = true;
  solver->run(all);
  solver->settings.robust = false;
  solver->settings.function_tolerance = kTolerance;
  const bool can_estimate = options.estimate_robot_sigma && n >= kMinSamplesForNoiseEstimate;
  const NoiseModel flag_noise =
      can_estimate ? robustNoise(solver->bundle, solver->settings.noise) : solver->settings.noise;
  if (can_estimate) solver->settings.noise = flag_noise;
  return unflagged(flagViews(solver->bundle, all, flag_noise, options.outlier_sigma));
}

/// Variance components: solves on `active`, re-estimates the noise levels, until they settle.
/// Each solve is polished (Gauss-Newton converges quadratically from a warm start, so that costs
/// about one iteration), so the solve whose levels held is the result.
internal::SolveInfo settleNoiseLevels(BundleSolver* solver, const std::vector<char>& active,
                                      bool can_estimate, int free_intrinsics) {
  internal::SolveInfo last;
  for (int round = 0; round < (can_estimate ? kMaxNoiseRounds : 1); ++round) {
    last = solver->run(active);
    if (!can_estimate) break;
    const NoiseModel next =
        estimateNoise(solver->bundle, active, solver->settings.noise, free_intrinsics);
    // A few percent in the weights moves the solution by far less than its uncertainty. The
    // levels kept are always the ones the last solve used.
    if (relativeChange(solver->settings.noise, next) < 0.03 || round + 1 == kMaxNoiseRounds) {
      break;
    }
    solver->settings.noise = next;
  }
  return last;
}

/// Step 6: re-solves on the inliers with settled noise levels, re-tests the excluded samples
/// (pixels alone) and re-flags, until the inlier set is stable. Returns why it cannot go on
/// (too few samples left), or "".
std::string solveInliers(BundleSolver* solver, const Options& options, int needed,
                         std::vector<char>* active, internal::SolveInfo* last) {
  const int free_intrinsics = static_cast<int>(internal::freeIntrinsics(solver->settings).size());
  for (int round = 0; round < kMaxInlierRounds; ++round) {
    const int inliers = countTrue(*active);
    if (inliers < needed) {
      std::ostringstream msg;
      msg << inliers << " samples left after removing " << solver->bundle.size() - inliers
          << " outliers, need at least " << needed;
      return msg.str();
    }
    const bool can_estimate =
        options.estimate_robot_sigma && inliers >= kMinSamplesForNoiseEstimate;
    // The first noise levels from the robust solution rather than from the given (or crudely
    // estimated) ones: the first re-weighted solve is then already close to the final one.
    if (can_estimate && round == 0 && options.reject_outliers) {
      solver->settings.noise =
          estimateNoise(solver->bundle, *active, solver->settings.noise, free_intrinsics);
    }
    *last = settleNoiseLevels(solver, *active, can_estimate, free_intrinsics);
    if (!options.reject_outliers) break;
    solver->resolveExcluded(*active);
    const std::vector<char> next = unflagged(
        flagViews(solver->bundle, *active, solver->settings.noise, options.outlier_sigma));
    if (next == *active) break;
    *active = next;
  }
  return {};
}

/// The uncertainty of both transforms from the covariance at the solution; false if singular.
bool fillUncertainty(const BundleSolver& solver, const std::vector<char>& active, Mount mount,
                     Result* result) {
  internal::HandEyeCovariance covariance;
  if (!solver.bundle.covariance(active, solver.settings, &covariance)) return false;
  result->camera_sigma_mm = translationSigma(covariance.robot_T_camera);
  result->camera_sigma_deg = geometry::radToDeg(rotationSigmaRad(covariance.robot_T_camera));
  const bool eye_to_hand = mount == Mount::kEyeToHand;
  result->camera_covariance =
      labelCovariance(covariance.robot_T_camera, eye_to_hand ? "base_T_camera" : "flange_T_camera",
                      eye_to_hand ? "base" : "flange");
  result->target_covariance =
      labelCovariance(covariance.robot_T_target, eye_to_hand ? "flange_T_target" : "base_T_target",
                      eye_to_hand ? "flange" : "base");
  return true;
}

void fillSolution(const BundleSolver& solver, const std::vector<char>& active,
                  const Options& options, Result* result) {
  const NoiseModel& noise = solver.settings.noise;
  result->robot_T_camera = solver.bundle.robotTCamera();
  result->robot_T_target = solver.bundle.robotTTarget();
  // Fixed intrinsics come back exactly as given; refined or estimated ones are calibrated.
  result->camera =
      solver.settings.intrinsics_free ? solver.bundle.camera() : options.initial_intrinsics;
  result->robot_sigma_mm = noise.robot_sigma_mm;
  result->robot_sigma_deg = geometry::radToDeg(noise.robot_sigma_rad);
  result->pixel_sigma = noise.pixel_sigma;
  result->samples_used = countTrue(active);
  result->outliers = solver.bundle.size() - countTrue(active);
  result->iterations = solver.iterations;
}

void describeCorrection(const std::array<double, 6>& c, const NoiseModel& noise,
                        SampleReport* report) {
  report->pose_correction = correctionTransform(c.data());
  report->pose_correction_mm = std::sqrt(c[3] * c[3] + c[4] * c[4] + c[5] * c[5]);
  report->pose_correction_deg =
      geometry::radToDeg(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]));
  report->pose_error_sigma = correctionChi(c, noise);
}

/// Per-sample reports (in input order) and the RMS over the inliers.
void fillSampleReports(const BundleSolver& solver, const std::vector<View>& views,
                       const std::vector<char>& active, Result* result) {
  double sum_sq = 0;
  int points = 0;
  for (int i = 0; i < solver.bundle.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto s = solver.bundle.stats(i, solver.settings.noise, false);
    SampleReport& report = result->samples[static_cast<std::size_t>(views[k].input_index)];
    report.outlier = !active[k];
    report.rms_px = s.rms();
    report.max_px = s.max_px;
    describeCorrection(solver.bundle.correction(i), solver.settings.noise, &report);
    if (active[k]) {
      sum_sq += s.sum_squared_px;
      points += s.points;
    } else {
      std::ostringstream note;
      note << "outlier: recorded pose off by " << report.pose_correction_mm << " mm, "
           << report.pose_correction_deg << " deg (" << report.pose_error_sigma
           << " sigma), reprojection RMS " << report.rms_px << " px";
      report.note = note.str();
    }
  }
  result->rms_px = points > 0 ? std::sqrt(sum_sq / points) : 0;
}

/// Step 7: uncertainty, solution and sample reports; returns the summary message.
std::string fillReport(const BundleSolver& solver, const std::vector<View>& views,
                       const std::vector<char>& active, const Options& options, Result* result) {
  const bool have_covariance = fillUncertainty(solver, active, options.mount, result);
  fillSolution(solver, active, options, result);
  fillSampleReports(solver, views, active, result);
  std::ostringstream msg;
  msg << result->samples_used << " of " << result->samples_total << " samples used, "
      << result->outliers << " outliers, rms " << result->rms_px << " px";
  if (!have_covariance) msg << "; covariance unavailable";
  return msg.str();
}

}  // namespace

Result calibrate(const std::vector<Eigen::Vector3d>& object_points,
                 const std::vector<Sample>& samples, const Options& options) {
  quietSolverLog();
  const Clocks started;
  Result result = blankResult(samples, options.mount);
  auto finish = [&](Status status, std::string message) {
    return finished(std::move(result), status, std::move(message), started);
  };
  if (std::string problem = optionsProblem(options); !problem.empty()) {
    return finish(Status::kInitialisationFailed, std::move(problem));
  }
  // 1. Usable samples, in a canonical order, with rotations about two non-parallel axes.
  std::vector<View> views = usableViews(object_points, samples, &result.samples);
  const int needed = samplesNeeded(options);
  if (static_cast<int>(views.size()) < needed) {
    return finish(Status::kTooFewSamples,
                  tooFewUsable(views.size(), samples.size(), needed, options));
  }
  const MotionCheck motion = checkMotion(recordedPoses(views));
  if (!motion.ok) return finish(Status::kDegenerateMotion, motion.message);

  // 2./3. Intrinsics and per-view poses, then the closed-form hand-eye start.
  const Start start = startValues(options, &views);
  if (!start.ok) return finish(Status::kInitialisationFailed, start.failure);

  // 4. The bundle, from the closed form, each correction starting at what its PnP pose implies.
  Bundle bundle(options.mount, views, start.camera, start.hand_eye.robot_T_camera,
                start.hand_eye.robot_T_target, options.circle_radius_mm);
  bundle.setImpliedCorrections();
  BundleSolver solver{bundle, bundleSettings(options)};

  // 5. Robust solve and a first flagging of outliers.
  std::vector<char> active(views.size(), 1);
  if (options.reject_outliers) {
    active = rejectOutliers(&solver, start.hand_eye.inconsistent, options, needed);
  }
  // 6. Re-solve on the inliers with re-estimated noise levels, until the inlier set is stable.
  internal::SolveInfo last;
  if (std::string problem = solveInliers(&solver, options, needed, &active, &last);
      !problem.empty()) {
    return finish(Status::kTooFewSamples, std::move(problem));
  }
  if (options.cancel != nullptr && options.cancel->load()) {
    return finish(Status::kCancelled, "cancelled before the solve ended");
  }
  if (!last.converged) {
    return finish(Status::kNoConvergence, "the solver did not converge: " + last.message);
  }
  // 7. Covariance, then the reports in input order.
  std::string summary = fillReport(solver, views, active, options, &result);
  return finish(Status::kSuccess, std::move(summary));
}

}  // namespace pickcell::calibration
