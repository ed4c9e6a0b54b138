#include "sim/image_effects.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace pickcell::sim {
namespace {

void requireGrey8(const cv::Mat& image, const char* what) {
  if (image.empty() || image.type() != CV_8UC1) {
    throw std::invalid_argument(std::string(what) + ": needs an 8-bit single-channel image");
  }
}

}  // namespace

void addGlare(cv::Mat& image, const GlareSpot& glare) {
  requireGrey8(image, "addGlare");
  if (!(glare.sigma_px > 0) || !std::isfinite(glare.peak)) {
    throw std::invalid_argument("addGlare: sigma_px must be > 0 and peak finite");
  }
  // Beyond 4 sigma the highlight adds less than 0.05 % of its peak: not worth a pixel.
  const double reach = 4.0 * glare.sigma_px;
  const int v0 = std::max(0, static_cast<int>(std::floor(glare.centre_px.y() - reach)));
  const int v1 = std::min(image.rows - 1, static_cast<int>(std::ceil(glare.centre_px.y() + reach)));
  const int u0 = std::max(0, static_cast<int>(std::floor(glare.centre_px.x() - reach)));
  const int u1 = std::min(image.cols - 1, static_cast<int>(std::ceil(glare.centre_px.x() + reach)));
  const double inv_two_var = 1.0 / (2.0 * glare.sigma_px * glare.sigma_px);
  for (int v = v0; v <= v1; ++v) {
    auto* row = image.ptr<std::uint8_t>(v);
    const double dv = v - glare.centre_px.y();
    for (int u = u0; u <= u1; ++u) {
      const double du = u - glare.centre_px.x();
      const double added = glare.peak * std::exp(-(du * du + dv * dv) * inv_two_var);
      row[u] = static_cast<std::uint8_t>(std::clamp(std::lround(row[u] + added), 0L, 255L));
    }
  }
}

void addOccluder(cv::Mat& image, const Occluder& occluder) {
  requireGrey8(image, "addOccluder");
  if (occluder.polygon_px.size() < 3) {
    throw std::invalid_argument("addOccluder: the polygon needs at least 3 points");
  }
  // cv::fillPoly with a shift of 8 fractional bits keeps the polygon's sub-pixel position.
  constexpr int kShift = 8;
  std::vector<cv::Point> points;
  for (const Eigen::Vector2d& p : occluder.polygon_px) {
    if (!p.allFinite()) throw std::invalid_argument("addOccluder: a polygon point is not finite");
    points.emplace_back(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                        static_cast<int>(std::lround(p.y() * (1 << kShift))));
  }
  const std::vector<std::vector<cv::Point>> polygons{points};
  cv::fillPoly(image, polygons, cv::Scalar(occluder.level), cv::LINE_AA, kShift);
}

}  // namespace pickcell::sim
