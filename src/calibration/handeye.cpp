// calibrate(): validation, start values, then the errors-in-variables bundle with outlier
// rejection and noise-level estimation. See handeye.hpp for the model.
#include "calibration/handeye.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <numeric>
#include <sstream>
#include <thread>
#include <tuple>

#include "calibration/closed_form.hpp"
#include "calibration/cost_functions.hpp"
#include "calibration/solver_internal.hpp"

namespace pickcell::calibration {
namespace {

using internal::Bundle;
using internal::NoiseModel;
using internal::View;

constexpr int kMinPoints = 4;
constexpr int kMinSamples = 3;
constexpr int kMinSamplesEstimate = 6;
/// Below this many inlier samples the noise levels are not estimated (too little redundancy).
constexpr int kMinSamplesForNoiseEstimate = 5;
/// At most n / 5 views are flagged as outliers (see flagViews).
constexpr int kMaxOutlierFractionInverse = 5;
/// At most this many solves to let the estimated noise levels settle.
constexpr int kMaxNoiseRounds = 6;
/// Sane bounds for estimated noise levels.
constexpr double kMinRobotSigmaMm = 1e-3, kMaxRobotSigmaMm = 5.0;
constexpr double kMinRobotSigmaDeg = 1e-4, kMaxRobotSigmaDeg = 1.0;
constexpr double kMinPixelSigma = 1e-3, kMaxPixelSigma = 5.0;
/// Median of the chi-square distribution with 3 degrees of freedom.
constexpr double kChiSquare3Median = 2.366;

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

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

struct Flagging {
  std::vector<double> chi;  ///< Mahalanobis norm of each view's correction
  std::vector<double> rms;
  std::vector<char> outlier;
};

double correctionChi(const std::array<double, 6>& c, const NoiseModel& noise) {
  double chi2 = 0;
  for (int k = 0; k < 3; ++k) {
    if (noise.robot_sigma_rad > 0)
      chi2 += std::pow(c[static_cast<std::size_t>(k)] / noise.robot_sigma_rad, 2);
    if (noise.robot_sigma_mm > 0)
      chi2 += std::pow(c[static_cast<std::size_t>(3 + k)] / noise.robot_sigma_mm, 2);
  }
  return std::sqrt(chi2);
}

/// Flags views whose pose correction is beyond `limit` sigmas, or whose reprojection RMS is
/// beyond `limit` times the typical one (a broken detection, or a bad pose with exact poses).
Flagging flagViews(const Bundle& bundle, const std::vector<char>& reference,
                   const NoiseModel& noise, double limit) {
  Flagging f;
  const int n = bundle.size();
  std::vector<double> reference_rms;
  for (int i = 0; i < n; ++i) {
    f.chi.push_back(correctionChi(bundle.correction(i), noise));
    f.rms.push_back(bundle.stats(i, noise, false).rms());
    if (reference[static_cast<std::size_t>(i)]) reference_rms.push_back(f.rms.back());
  }
  const double rms_limit = limit * std::max(median(reference_rms), 0.25 * noise.pixel_sigma);
  std::vector<std::pair<double, int>> flagged;  // (how far past the limits, view)
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    f.outlier.push_back(f.chi[k] > limit || f.rms[k] > rms_limit);
    if (f.outlier.back()) flagged.emplace_back(std::max(f.chi[k] / limit, f.rms[k] / rms_limit), i);
  }
  // Gross errors are rare by nature: when more than a fifth of the views look like outliers, the
  // noise levels (not the views) are wrong, as on small real sets whose robot errors are
  // mm-sized. Only the worst fifth is flagged then; at least one can always be flagged.
  const std::size_t cap = static_cast<std::size_t>(std::max(1, n / kMaxOutlierFractionInverse));
  if (flagged.size() > cap) {
    std::sort(flagged.begin(), flagged.end(), std::greater<>());
    for (std::size_t j = cap; j < flagged.size(); ++j) {
      f.outlier[static_cast<std::size_t>(flagged[j].second)] = 0;
    }
  }
  return f;
}

/// Robust (median-based) robot noise level from the corrections, for flagging after the robust
/// first solve when the given sigmas may be wrong.
NoiseModel robustNoise(const Bundle& bundle, const NoiseModel& given) {
  NoiseModel noise = given;
  std::vector<double> rot, trans;
  for (int i = 0; i < bundle.size(); ++i) {
    const auto& c = bundle.correction(i);
    rot.push_back(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    trans.push_back(c[3] * c[3] + c[4] * c[4] + c[5] * c[5]);
  }
  if (given.robot_sigma_rad > 0) {
    noise.robot_sigma_rad =
        std::clamp(std::sqrt(median(rot) / kChiSquare3Median),
                   geometry::degToRad(kMinRobotSigmaDeg), geometry::degToRad(kMaxRobotSigmaDeg));
  }
  if (given.robot_sigma_mm > 0) {
    noise.robot_sigma_mm = std::clamp(std::sqrt(median(trans) / kChiSquare3Median),
                                      kMinRobotSigmaMm, kMaxRobotSigmaMm);
  }
  return noise;
}

/// Variance-component estimation: each group's variance is its weighted square sum over its
/// redundancy, r_group = n_group - tr(N^-1 N_group). The per-view corrections are taken as
/// conditionally independent given the shared unknowns (A_i = H_i + P); the hand-eye unknowns
/// (6 rotational, 6 translational dof) are charged to the pose priors, which alone fix them, and
/// the free intrinsics to the pixels.
NoiseModel estimateNoise(const Bundle& bundle, const std::vector<char>& active,
                         const NoiseModel& noise, int free_intrinsics) {
  double rot_sum = 0, trans_sum = 0, px_sum = 0;
  double r_rot = 0, r_trans = 0, r_px = 0;
  const bool rot_free = noise.robot_sigma_rad > 0;
  const bool trans_free = noise.robot_sigma_mm > 0;
  for (int i = 0; i < bundle.size(); ++i) {
    if (!active[static_cast<std::size_t>(i)]) continue;
    const auto s = bundle.stats(i, noise, rot_free || trans_free);
    px_sum += s.sum_squared_px;
    r_px += 2.0 * s.points;
    const auto& c = bundle.correction(i);
    Eigen::Matrix<double, 6, 1> prior = Eigen::Matrix<double, 6, 1>::Zero();
    for (int k = 0; k < 3; ++k) {
      if (rot_free) prior(k) = 1.0 / (noise.robot_sigma_rad * noise.robot_sigma_rad);
      if (trans_free) prior(3 + k) = 1.0 / (noise.robot_sigma_mm * noise.robot_sigma_mm);
    }
    std::vector<int> free;
    for (int k = 0; k < 6; ++k) {
      if (prior(k) > 0) free.push_back(k);
    }
    if (!free.empty()) {
      const int m = static_cast<int>(free.size());
      Eigen::MatrixXd a(m, m);
      Eigen::VectorXd p(m);
      for (int r = 0; r < m; ++r) {
        p(r) = prior(free[static_cast<std::size_t>(r)]);
        for (int q = 0; q < m; ++q) {
          a(r, q) =
              s.information(free[static_cast<std::size_t>(r)], free[static_cast<std::size_t>(q)]);
        }
      }
      a.diagonal() += p;
      const Eigen::MatrixXd share = a.inverse() * p.asDiagonal();  // A^-1 P
      for (int r = 0; r < m; ++r) {
        const int k = free[static_cast<std::size_t>(r)];
        (k < 3 ? r_rot : r_trans) += 1.0 - share(r, r);
        r_px -= 1.0 - share(r, r);  // the rest of the correction is fixed by the pixels
      }
    }
    for (int k = 0; k < 3; ++k) {
      rot_sum += c[static_cast<std::size_t>(k)] * c[static_cast<std::size_t>(k)];
      trans_sum += c[static_cast<std::size_t>(3 + k)] * c[static_cast<std::size_t>(3 + k)];
    }
  }
  (rot_free ? r_rot : r_px) -= 6.0;
  (trans_free ? r_trans : r_px) -= 6.0;
  r_px -= free_intrinsics;
  NoiseModel next = noise;
  if (r_px > 1) {
    next.pixel_sigma = std::clamp(std::sqrt(px_sum / r_px), kMinPixelSigma, kMaxPixelSigma);
  }
  if (rot_free && r_rot > 1) {
    next.robot_sigma_rad =
        std::clamp(std::sqrt(rot_sum / r_rot), geometry::degToRad(kMinRobotSigmaDeg),
                   geometry::degToRad(kMaxRobotSigmaDeg));
  }
  if (trans_free && r_trans > 1) {
    next.robot_sigma_mm =
        std::clamp(std::sqrt(trans_sum / r_trans), kMinRobotSigmaMm, kMaxRobotSigmaMm);
  }
  return next;
}

double relativeChange(const NoiseModel& a, const NoiseModel& b) {
  auto rel = [](double x, double y) { return x > 0 ? std::abs(x - y) / x : 0.0; };
  return std::max({rel(a.pixel_sigma, b.pixel_sigma), rel(a.robot_sigma_mm, b.robot_sigma_mm),
                   rel(a.robot_sigma_rad, b.robot_sigma_rad)});
}

int countTrue(const std::vector<char>& v) {
  return static_cast<int>(std::count(v.begin(), v.end(), char{1}));
}

}  // namespace

Result calibrate(const std::vector<Eigen::Vector3d>& object_points,
                 const std::vector<Sample>& samples, const Options& options) {
  const auto started = std::chrono::steady_clock::now();
  const std::clock_t cpu_started = std::clock();
  Result result;
  result.mount = options.mount;
  result.samples_total = static_cast<int>(samples.size());
  result.samples.resize(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) result.samples[i].name = samples[i].name;
  auto finish = [&](Status status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.solve_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    result.cpu_seconds = static_cast<double>(std::clock() - cpu_started) / CLOCKS_PER_SEC;
    return result;
  };

  // Options sanity.
  const bool estimate_intrinsics = options.intrinsics_mode == IntrinsicsMode::kEstimate;
  const auto& nominal = options.initial_intrinsics;
  if (!estimate_intrinsics &&
      (nominal.fx <= 0 || nominal.fy <= 0 || nominal.width <= 0 || nominal.height <= 0)) {
    return finish(Status::kInitialisationFailed,
                  "initial_intrinsics must have positive fx, fy, width and height");
  }
  if (!(options.pixel_sigma > 0) || options.robot_sigma_mm < 0 || options.robot_sigma_deg < 0 ||
      !(options.outlier_sigma > 0)) {
    return finish(Status::kInitialisationFailed,
                  "pixel_sigma and outlier_sigma must be positive, robot sigmas non-negative");
  }

  // 1. Usable samples, in a canonical order.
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
      result.samples[static_cast<std::size_t>(index)].used = false;
      result.samples[static_cast<std::size_t>(index)].note = problem;
      continue;
    }
    views.push_back(std::move(view));
  }
  const int needed = estimate_intrinsics ? kMinSamplesEstimate : kMinSamples;
  if (static_cast<int>(views.size()) < needed) {
    std::ostringstream msg;
    msg << views.size() << " usable samples of " << samples.size() << ", need at least " << needed
        << (estimate_intrinsics ? " to estimate intrinsics" : "") << " (each with >= " << kMinPoints
        << " points)";
    return finish(Status::kTooFewSamples, msg.str());
  }
  std::vector<geometry::Transform> recorded;
  for (const auto& v : views) recorded.push_back(v.base_T_flange);
  const MotionCheck motion = checkMotion(recorded);
  if (!motion.ok) return finish(Status::kDegenerateMotion, motion.message);

  // 2./3. Intrinsics and per-view poses, then the closed-form hand-eye start.
  vision::CameraIntrinsics camera = nominal;
  std::string failure;
  if (estimate_intrinsics) {
    if (!internal::estimateIntrinsics(nominal, options.refine_k3, &views, &camera, &failure)) {
      return finish(Status::kInitialisationFailed, failure);
    }
  } else if (!internal::estimateViewPoses(camera, &views, &failure)) {
    return finish(Status::kInitialisationFailed, failure);
  }
  std::vector<geometry::Transform> camera_T_target;
  for (const auto& v : views) camera_T_target.push_back(v.camera_T_target);
  const ClosedForm start = robustClosedFormHandEye(options.mount, recorded, camera_T_target);
  if (!start.ok) return finish(Status::kInitialisationFailed, start.failure);

  // 4. The bundle.
  Bundle bundle(options.mount, views, camera, start.robot_T_camera, start.robot_T_target);
  bundle.setImpliedCorrections();
  Bundle::Settings settings;
  settings.noise = {options.pixel_sigma, options.robot_sigma_mm,
                    geometry::degToRad(options.robot_sigma_deg)};
  settings.intrinsics_free = options.intrinsics_mode != IntrinsicsMode::kFixed;
  settings.refine_k3 = options.refine_k3;
  settings.threads = options.threads > 0
                         ? options.threads
                         : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  settings.max_iterations = options.max_iterations;
  const int free_intrinsics = settings.intrinsics_free ? (options.refine_k3 ? 9 : 8) : 0;
  const int n = static_cast<int>(views.size());
  std::vector<char> all(static_cast<std::size_t>(n), 1);
  std::vector<char> active = all;
  int iterations = 0;
  std::vector<std::string> notes;
  // Solves that only feed the outlier flagging need not be polished.
  constexpr double kFlaggingTolerance = 1e-4;
  constexpr double kTolerance = 1e-10;
  // Levenberg-Marquardt's default start (a 1e4 trust region) damps the first steps so much that
  // the steps then grow by 3x per iteration for many iterations; every solve here starts near
  // enough to its optimum (closed form, then warm starts) for full Gauss-Newton steps, and a
  // rejected step shrinks the region anyway.
  settings.initial_trust_region_radius = 1e10;
  auto run = [&](const std::vector<char>& set) {
    const internal::SolveInfo info = bundle.solve(set, settings);
    iterations += info.iterations;
    return info;
  };
  auto resolveExcluded = [&](const std::vector<char>& set) {
    for (int i = 0; i < n; ++i) {
      if (!set[static_cast<std::size_t>(i)]) bundle.solveCorrection(i, settings);
    }
  };

  if (options.reject_outliers) {
    // Stage 0: plain least squares without the samples the closed form found inconsistent, to
    // bring everything (intrinsics included) near the solution; stage 1: all samples with robust
    // losses, so that grossly wrong poses lose their pull and show as large corrections.
    settings.function_tolerance = kFlaggingTolerance;
    std::vector<char> consistent = all;
    for (int i : start.inconsistent) consistent[static_cast<std::size_t>(i)] = 0;
    if (countTrue(consistent) >= needed && !start.inconsistent.empty()) {
      run(consistent);
      resolveExcluded(consistent);
    }
    settings.robust = true;
    run(all);
    settings.robust = false;
    const bool can_estimate = options.estimate_robot_sigma && n >= kMinSamplesForNoiseEstimate;
    const NoiseModel flag_noise =
        can_estimate ? robustNoise(bundle, settings.noise) : settings.noise;
    const Flagging first = flagViews(bundle, all, flag_noise, options.outlier_sigma);
    for (int i = 0; i < n; ++i)
      active[static_cast<std::size_t>(i)] = !first.outlier[static_cast<std::size_t>(i)];
    if (can_estimate) settings.noise = flag_noise;
  }
  settings.function_tolerance = kTolerance;

  internal::SolveInfo last;
  for (int round = 0; round < 4; ++round) {
    if (countTrue(active) < needed) {
      std::ostringstream msg;
      msg << countTrue(active) << " samples left after removing " << n - countTrue(active)
          << " outliers, need at least " << needed;
      return finish(Status::kTooFewSamples, msg.str());
    }
    const bool can_estimate =
        options.estimate_robot_sigma && countTrue(active) >= kMinSamplesForNoiseEstimate;
    // The first noise levels from the robust solution rather than from the given (or crudely
    // estimated) ones: the first re-weighted solve is then already close to the final one.
    if (can_estimate && round == 0 && options.reject_outliers) {
      settings.noise = estimateNoise(bundle, active, settings.noise, free_intrinsics);
    }
    // Variance components: solve, re-estimate the levels, until they settle. Each solve is
    // polished (Gauss-Newton converges quadratically from a warm start, so that costs about one
    // iteration), so the solve whose levels held is the result.
    for (int vce = 0; vce < (can_estimate ? kMaxNoiseRounds : 1); ++vce) {
      last = run(active);
      if (!can_estimate) break;
      const NoiseModel next = estimateNoise(bundle, active, settings.noise, free_intrinsics);
      // A few percent in the weights moves the solution by far less than its uncertainty. The
      // levels kept are always the ones the last solve used.
      if (relativeChange(settings.noise, next) < 0.03 || vce + 1 == kMaxNoiseRounds) break;
      settings.noise = next;
    }
    if (!options.reject_outliers) break;
    resolveExcluded(active);
    const Flagging f = flagViews(bundle, active, settings.noise, options.outlier_sigma);
    std::vector<char> next(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i)
      next[static_cast<std::size_t>(i)] = !f.outlier[static_cast<std::size_t>(i)];
    if (next == active) break;
    active = next;
  }
  if (!last.converged) {
    return finish(Status::kNoConvergence, "the solver did not converge: " + last.message);
  }

  // 6. Uncertainty, then the reports in input order.
  double sigma_mm = 0, sigma_rad = 0;
  if (bundle.cameraUncertainty(active, settings, &sigma_mm, &sigma_rad)) {
    result.camera_sigma_mm = sigma_mm;
    result.camera_sigma_deg = geometry::radToDeg(sigma_rad);
  } else {
    notes.push_back("covariance unavailable");
  }
  result.robot_T_camera = bundle.robotTCamera();
  result.robot_T_target = bundle.robotTTarget();
  // Fixed intrinsics come back exactly as given; refined or estimated ones are calibrated.
  result.camera = settings.intrinsics_free ? bundle.camera() : nominal;
  result.robot_sigma_mm = settings.noise.robot_sigma_mm;
  result.robot_sigma_deg = geometry::radToDeg(settings.noise.robot_sigma_rad);
  result.pixel_sigma = settings.noise.pixel_sigma;
  result.samples_used = countTrue(active);
  result.outliers = n - countTrue(active);
  result.iterations = iterations;
  double sum_sq = 0;
  int points = 0;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto s = bundle.stats(i, settings.noise, false);
    SampleReport& report = result.samples[static_cast<std::size_t>(views[k].input_index)];
    report.outlier = !active[k];
    report.rms_px = s.rms();
    report.max_px = s.max_px;
    const auto& c = bundle.correction(i);
    report.pose_correction = correctionTransform(c.data());
    report.pose_correction_mm = std::sqrt(c[3] * c[3] + c[4] * c[4] + c[5] * c[5]);
    report.pose_correction_deg =
        geometry::radToDeg(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]));
    report.pose_error_sigma = correctionChi(c, settings.noise);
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
  result.rms_px = points > 0 ? std::sqrt(sum_sq / points) : 0;
  std::ostringstream msg;
  msg << result.samples_used << " of " << result.samples_total << " samples used, "
      << result.outliers << " outliers, rms " << result.rms_px << " px";
  for (const auto& note : notes) msg << "; " << note;
  return finish(Status::kSuccess, msg.str());
}

}  // namespace pickcell::calibration
