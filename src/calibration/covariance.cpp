#include "calibration/covariance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "geometry/transform.hpp"

namespace pickcell::calibration {

LabelledCovariance labelCovariance(const PoseCovariance& covariance, std::string transform,
                                   std::string frame) {
  LabelledCovariance out;
  out.available = covariance.allFinite();
  out.transform = std::move(transform);
  out.frame = std::move(frame);
  if (!out.available) return out;
  Eigen::Matrix<double, 6, 1> sd;  // in the raw units (mm, rad)
  for (int k = 0; k < 6; ++k) sd(k) = std::sqrt(std::max(0.0, covariance(k, k)));
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      const double scale = sd(i) * sd(j);
      out.correlation(i, j) = i == j        ? 1.0
                              : scale > 0.0 ? std::clamp(covariance(i, j) / scale, -1.0, 1.0)
                                            : 0.0;
    }
  }
  out.sigma.head<3>() = sd.head<3>();
  for (int k = 3; k < 6; ++k) out.sigma(k) = geometry::radToDeg(sd(k));
  return out;
}

double translationSigma(const PoseCovariance& covariance) {
  return std::sqrt(std::max(0.0, covariance.topLeftCorner<3, 3>().trace()));
}

double rotationSigmaRad(const PoseCovariance& covariance) {
  return std::sqrt(std::max(0.0, covariance.bottomRightCorner<3, 3>().trace()));
}

std::string formatCovariance(const LabelledCovariance& covariance) {
  if (!covariance.available) return {};
  std::string out = covariance.transform + ": 1 sigma and correlations, along " + covariance.frame +
                    "'s axes (rotations: small rotation vector applied on the " + "left)\n";
  char cell[32];
  std::snprintf(cell, sizeof cell, "  %-8s %9s", "", "sigma");
  out += cell;
  for (const auto& label : covariance.labels) {
    std::snprintf(cell, sizeof cell, " %7s", label.substr(0, 2).c_str());
    out += cell;
  }
  out += '\n';
  for (int i = 0; i < 6; ++i) {
    // mm to 0.1 um, degrees to 0.00001 (0.04 arcsec): below any cell's uncertainty.
    const auto& label = covariance.labels[static_cast<std::size_t>(i)];
    std::snprintf(cell, sizeof cell, "  %-8s %9.*f", label.c_str(), i < 3 ? 4 : 5,
                  covariance.sigma(i));
    out += cell;
    for (int j = 0; j < 6; ++j) {
      std::snprintf(cell, sizeof cell, " %7.3f", covariance.correlation(i, j));
      out += cell;
    }
    out += '\n';
  }
  return out;
}

}  // namespace pickcell::calibration
