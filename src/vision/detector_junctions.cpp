// The last check of a found chessboard: is each corner a clean junction? A highlight or a cable
// across a junction pulls both OpenCV's detectors and cv::cornerSubPix off it by pixels while the
// board's layout still holds (measured on rendered glare and cable views: corners 1-4.5 px from
// the truth, inside the layout check's 0.2 spacings). The position of a clean junction does not
// depend on the refinement window; a disturbed one does. So each corner is refined twice, with the
// usual window (a third of the square) and with half of it, and a corner whose two answers differ
// is left out: the view keeps its clean corners (each is identified by its grid position), or is
// refused when too many are lost.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

// The smallest distance between grid neighbours of a row-major labelling, pixels.
double neighbourSpacing(const std::vector<Eigen::Vector2d>& points, int rows, int cols) {
  double best = std::numeric_limits<double>::infinity();
  const auto at = [&](int i, int j) { return points[static_cast<std::size_t>(i * cols + j)]; };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (j + 1 < cols) best = std::min(best, (at(i, j + 1) - at(i, j)).norm());
      if (i + 1 < rows) best = std::min(best, (at(i + 1, j) - at(i, j)).norm());
    }
  }
  return best;
}

std::vector<cv::Point2f> refined(const cv::Mat& gray, const std::vector<cv::Point2f>& start,
                                 int half) {
  std::vector<cv::Point2f> out = start;
  cv::cornerSubPix(gray, out, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
  return out;
}

// How far the window around `c` is from point symmetry: an X-junction seen through a locally
// affine view is point-symmetric, so the odd part of the window, I(c + d) - I(c - d), is noise plus
// the linear ramp a smooth highlight adds. Returns the RMS of what a plane through the origin
// (that ramp) leaves of the odd part, over the window's grey-level range; a line or an edge
// entering the window on one side raises it.
double asymmetry(const cv::Mat& gray, const cv::Point2f& c, int half) {
  const int n = 2 * half + 1;
  cv::Mat patch;
  cv::getRectSubPix(gray, cv::Size(n, n), c, patch, CV_32F);
  cv::Mat turned;
  cv::flip(patch, turned, -1);
  double sxx = 0, sxy = 0, syy = 0, sxo = 0, syo = 0, soo = 0;
  for (int v = 0; v < n; ++v) {
    for (int u = 0; u < n; ++u) {
      const double x = u - half, y = v - half;
      const double odd = patch.at<float>(v, u) - turned.at<float>(v, u);
      sxx += x * x, sxy += x * y, syy += y * y, sxo += x * odd, syo += y * odd, soo += odd * odd;
    }
  }
  double lo = 0, hi = 0;
  cv::minMaxLoc(patch, &lo, &hi);
  // Least squares of odd = a x + b y; what is left is soo - [sxo syo] M^-1 [sxo syo]^T.
  const double det = sxx * syy - sxy * sxy;
  const double explained = (syy * sxo * sxo - 2 * sxy * sxo * syo + sxx * syo * syo) / det;
  const double rms = std::sqrt(std::max(0.0, soo - explained) / (n * n));
  return hi > lo ? rms / (hi - lo) : 1.0;
}

double median(std::vector<double> values) {
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

}  // namespace

JunctionCheck checkJunctions(const cv::Mat& gray, const TargetSpec& target, Detection* detection) {
  JunctionCheck check;
  std::vector<Eigen::Vector2d>& points = detection->image_points;
  if (!detection->found || points.size() != static_cast<std::size_t>(target.pointCount())) {
    return check;
  }
  const double spacing = neighbourSpacing(points, target.rows, target.cols);
  if (!(spacing >= 6.0)) return check;  // too small to refine; the layout check has spoken
  const int half = std::clamp(static_cast<int>(spacing / 3.0), 2, 10);
  const int small = std::max(3, half / 2);
  std::vector<cv::Point2f> start;
  for (const Eigen::Vector2d& p : points) {
    start.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  const std::vector<cv::Point2f> wide = refined(gray, start, half);
  const std::vector<cv::Point2f> narrow = refined(gray, start, small);
  std::vector<double> disagreement(start.size());
  for (std::size_t k = 0; k < start.size(); ++k) disagreement[k] = cv::norm(wide[k] - narrow[k]);
  // Noise and blur spread both measures on every corner alike: the limits grow with the image's
  // typical value, the median (most corners are clean).
  check.limit_px = std::max(kMinJunctionDisagreementLimitPx,
                            kJunctionDisagreementPerMedian * median(disagreement));
  std::vector<double> odd(start.size());
  for (std::size_t k = 0; k < start.size(); ++k) odd[k] = asymmetry(gray, wide[k], half);
  check.asymmetry_limit =
      std::max(kMinJunctionAsymmetryLimit, kJunctionDisagreementPerMedian * median(odd));
  std::vector<Eigen::Vector2d> kept;
  std::vector<int> indices;
  for (std::size_t k = 0; k < start.size(); ++k) {
    const double moved = cv::norm(wide[k] - start[k]);
    if (disagreement[k] > check.limit_px || odd[k] > check.asymmetry_limit || moved > 0.6 * half) {
      ++check.dropped;
      continue;
    }
    check.worst_kept_px = std::max(check.worst_kept_px, disagreement[k]);
    check.worst_kept_asymmetry = std::max(check.worst_kept_asymmetry, odd[k]);
    kept.emplace_back(wide[k].x, wide[k].y);
    indices.push_back(detection->object_indices[k]);
  }
  const int total = target.pointCount();
  if (check.dropped * 4 > total) {
    detection->found = false;
    detection->failure = "target not found: " + std::to_string(check.dropped) + " of " +
                         std::to_string(total) +
                         " chessboard corners are no clean junction (glare or something across "
                         "the board?); at most a quarter may be left out";
    points.clear();
    detection->object_indices.clear();
    return check;
  }
  points = std::move(kept);
  detection->object_indices = std::move(indices);
  return check;
}

}  // namespace pickcell::vision::internal
