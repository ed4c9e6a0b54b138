// Outlier flagging and the noise levels of the errors-in-variables model: robust levels from the
// corrections, variance components from the weighted residuals.
#include <algorithm>
#include <cmath>
#include <functional>
#include <utility>

#include <Eigen/LU>

#include "calibration/solver_internal.hpp"

namespace pickcell::calibration::internal {
namespace {

/// At most n / 5 views are flagged as outliers (see flagViews).
constexpr int kMaxOutlierFractionInverse = 5;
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

/// One group of measurements in the variance-component estimation.
struct Component {
  double sum = 0;         ///< weighted square sum
  double redundancy = 0;  ///< its share of the degrees of freedom
};

/// Splits the redundancy of one view's free correction parts between their priors and the view's
/// pixels: part k goes 1 - (A^-1 P)_kk to its prior, A = information + P, and the rest is fixed
/// by the pixels.
void shareCorrectionRedundancy(const Eigen::Matrix<double, 6, 6>& information,
                               const NoiseModel& noise, Component* rot, Component* trans,
                               Component* px) {
  Eigen::Matrix<double, 6, 1> prior = Eigen::Matrix<double, 6, 1>::Zero();
  for (int k = 0; k < 3; ++k) {
    if (noise.robot_sigma_rad > 0) prior(k) = 1.0 / (noise.robot_sigma_rad * noise.robot_sigma_rad);
    if (noise.robot_sigma_mm > 0)
      prior(3 + k) = 1.0 / (noise.robot_sigma_mm * noise.robot_sigma_mm);
  }
  std::vector<int> free;
  for (int k = 0; k < 6; ++k) {
    if (prior(k) > 0) free.push_back(k);
  }
  if (free.empty()) return;
  const int m = static_cast<int>(free.size());
  Eigen::MatrixXd a(m, m);
  Eigen::VectorXd p(m);
  for (int r = 0; r < m; ++r) {
    p(r) = prior(free[static_cast<std::size_t>(r)]);
    for (int q = 0; q < m; ++q) {
      a(r, q) = information(free[static_cast<std::size_t>(r)], free[static_cast<std::size_t>(q)]);
    }
  }
  a.diagonal() += p;
  const Eigen::MatrixXd share = a.inverse() * p.asDiagonal();  // A^-1 P
  for (int r = 0; r < m; ++r) {
    const int k = free[static_cast<std::size_t>(r)];
    (k < 3 ? rot : trans)->redundancy += 1.0 - share(r, r);
    px->redundancy -= 1.0 - share(r, r);
  }
}

}  // namespace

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
  Component rot, trans, px;
  const bool rot_free = noise.robot_sigma_rad > 0;
  const bool trans_free = noise.robot_sigma_mm > 0;
  for (int i = 0; i < bundle.size(); ++i) {
    if (!active[static_cast<std::size_t>(i)]) continue;
    const auto s = bundle.stats(i, noise, rot_free || trans_free);
    px.sum += s.sum_squared_px;
    px.redundancy += 2.0 * s.points;
    shareCorrectionRedundancy(s.information, noise, &rot, &trans, &px);
    const auto& c = bundle.correction(i);
    for (int k = 0; k < 3; ++k) {
      rot.sum += c[static_cast<std::size_t>(k)] * c[static_cast<std::size_t>(k)];
      trans.sum += c[static_cast<std::size_t>(3 + k)] * c[static_cast<std::size_t>(3 + k)];
    }
  }
  (rot_free ? rot : px).redundancy -= 6.0;
  (trans_free ? trans : px).redundancy -= 6.0;
  px.redundancy -= free_intrinsics;
  NoiseModel next = noise;
  if (px.redundancy > 1) {
    next.pixel_sigma =
        std::clamp(std::sqrt(px.sum / px.redundancy), kMinPixelSigma, kMaxPixelSigma);
  }
  if (rot_free && rot.redundancy > 1) {
    next.robot_sigma_rad =
        std::clamp(std::sqrt(rot.sum / rot.redundancy), geometry::degToRad(kMinRobotSigmaDeg),
                   geometry::degToRad(kMaxRobotSigmaDeg));
  }
  if (trans_free && trans.redundancy > 1) {
    next.robot_sigma_mm =
        std::clamp(std::sqrt(trans.sum / trans.redundancy), kMinRobotSigmaMm, kMaxRobotSigmaMm);
  }
  return next;
}

double relativeChange(const NoiseModel& a, const NoiseModel& b) {
  auto rel = [](double x, double y) { return x > 0 ? std::abs(x - y) / x : 0.0; };
  return std::max({rel(a.pixel_sigma, b.pixel_sigma), rel(a.robot_sigma_mm, b.robot_sigma_mm),
                   rel(a.robot_sigma_rad, b.robot_sigma_rad)});
}

}  // namespace pickcell::calibration::internal
