// Chessboard detection, coarse to fine (detector.hpp; README "Targets and detection").
//
// 1. OpenCV's quad-based cv::findChessboardCorners (its fast check on; both polarities) on the
//    image downscaled to about 960 px (a few ms; the fast check rejects most images quickly); the
//    corners are refined on the full image (cv::cornerSubPix).
// 2. An X-junction count on the image downscaled to ~480 px (saddlePointCount): an image with too
// few
//    chessboard-like junctions for the target is reported not found here.
// 3. The quad detector on the full image, then cv::findChessboardCornersSB, the slow thorough
//    search (upsampled for accuracy, then exhaustive), on the full image.
// 4. Whatever found the board, every corner is refined on the full image and checked for a clean
//    junction (detector_junctions.cpp): corners under glare or a cable are left out.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

using Eigen::Vector2d;

// The quad detector's search level: halved while the shorter side stays >= this. Its own
// corners are good to about 0.3 px there, well inside cornerSubPix's reach on the full image.
constexpr int kQuadSearchMinSide = 600;
// The junction count runs where a 1920 x 1200 image's squares keep >= ~5 px.
constexpr int kSaddleSearchMinSide = 480;

cv::Mat downscaled(const cv::Mat& gray, int min_side, int* scale) {
  cv::Mat level = gray;
  *scale = 1;
  while (std::min(level.cols, level.rows) / 2 >= min_side) {
    cv::Mat down;
    cv::pyrDown(level, down);
    level = down;
    *scale *= 2;
  }
  return level;
}

// The smallest distance between grid neighbours (row-major labelling), pixels.
double smallestSpacing(const std::vector<cv::Point2f>& corners, int rows, int cols) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const cv::Point2f& p = corners[static_cast<std::size_t>(i * cols + j)];
      if (j + 1 < cols) {
        best = std::min(best, cv::norm(corners[static_cast<std::size_t>(i * cols + j + 1)] - p));
      }
      if (i + 1 < rows) {
        best = std::min(best, cv::norm(corners[static_cast<std::size_t>((i + 1) * cols + j)] - p));
      }
    }
  }
  return best;
}

// Refines corners (full-resolution pixels, row-major) on the full image. The window stays within
// a third of the square so that no neighbouring corner enters it. A corner that moved further
// than its window was not near a junction (a cable across the board makes a false one nearby): it
// keeps its coarse position, which the junction check leaves out again (it moves as far there).
// False when more than a quarter did: then the board itself is in doubt.
bool refineCorners(const cv::Mat& gray, int rows, int cols, std::vector<cv::Point2f>* corners) {
  const double spacing = smallestSpacing(*corners, rows, cols);
  if (!(spacing >= 6.0)) return false;
  const int half = std::clamp(static_cast<int>(spacing / 3.0), 2, 10);
  const std::vector<cv::Point2f> coarse = *corners;
  cv::cornerSubPix(gray, *corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
  std::size_t strayed = 0;
  for (std::size_t k = 0; k < coarse.size(); ++k) {
    if (cv::norm((*corners)[k] - coarse[k]) > 0.6 * half) {
      (*corners)[k] = coarse[k];
      ++strayed;
    }
  }
  return 4 * strayed <= coarse.size();
}

// The quad detector on `level` (`scale` times coarser than `gray`), corners refined on `gray`.
// It looks for dark squares on a light board; a light-on-dark print is given to it inverted.
// Without its adaptive threshold: with it, a light-on-dark print (not inverted) costs it seconds.
bool quadSearch(const cv::Mat& gray, const cv::Mat& level, int scale, const TargetSpec& target,
                std::vector<cv::Point2f>* corners) {
  const int flags = cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  std::vector<cv::Point2f> found;
  const cv::Size pattern(target.cols, target.rows);
  if (!cv::findChessboardCorners(level, pattern, found, flags)) {
    const cv::Mat inverted = 255 - level;
    if (!cv::findChessboardCorners(inverted, pattern, found, flags)) return false;
  }
  if (found.size() != static_cast<std::size_t>(target.pointCount())) return false;
  // A pyrDown pixel (x, y) is centred on the finer pixels (2x, 2y) .. (2x + 1, 2y + 1).
  const float s = static_cast<float>(scale);
  for (auto& p : found) p = cv::Point2f((p.x + 0.5f) * s - 0.5f, (p.y + 0.5f) * s - 0.5f);
  // The quad detector's own refinement is coarse (a 5 x 5 window, 0.1 px steps).
  if (!refineCorners(gray, target.rows, target.cols, &found)) return false;
  *corners = found;
  return true;
}

// OpenCV's thorough search on the full image: the upsampled (CALIB_CB_ACCURACY) search first, for
// its accuracy; it loses some low-contrast boards that the plain exhaustive search still finds.
bool sectorSearch(const cv::Mat& gray, const TargetSpec& target,
                  std::vector<cv::Point2f>* corners) {
  constexpr int kAccuracy = cv::CALIB_CB_ACCURACY;
  constexpr int kExhaustive = cv::CALIB_CB_EXHAUSTIVE;
  for (const int flags : {kAccuracy, kAccuracy | kExhaustive, kExhaustive}) {
    if (cv::findChessboardCornersSB(gray, cv::Size(target.cols, target.rows), *corners,
                                    cv::CALIB_CB_NORMALIZE_IMAGE | flags) &&
        corners->size() == static_cast<std::size_t>(target.pointCount())) {
      return true;
    }
  }
  return false;
}

// The ring test of one junction candidate: grey levels on a circle around it. An X-junction is
// point-symmetric (any view of it, locally affine, stays so) and its ring a square wave of two
// periods: a strong second harmonic carrying most of the ring's variation, a weak first one, and
// the centre at the ring's mean. An edge, a blob or an L-corner has a strong first harmonic; a
// thin line (also point-symmetric) spreads its variation over many harmonics and its centre is
// off the mean. Measured on ViSP's real images: the 54 corners of the 9 x 6 board and 5-11 spots
// in the eye-to-hand scene (AprilTag cells), against 130 with the harmonics alone.
bool looksLikeXJunction(const cv::Mat& smooth, int x, int y) {
  constexpr int kSamples = 16;
  constexpr double kRadius = 3.0;
  // A 2nd harmonic of 6 grey levels: a junction of squares ~10 grey levels apart.
  constexpr double kMinAmplitude = 6.0;
  // A square wave of equal halves has 81 % of its variation in its fundamental; sectors of 36 and
  // 144 degrees (a steep view) still 50 %.
  constexpr double kMinFundamentalShare = 0.5;
  if (x < 4 || y < 4 || x >= smooth.cols - 4 || y >= smooth.rows - 4) return false;
  double c1 = 0, s1 = 0, c2 = 0, s2 = 0, sum = 0, sum_sq = 0;
  for (int k = 0; k < kSamples; ++k) {
    const double a = 2.0 * M_PI * k / kSamples;
    const int u = x + static_cast<int>(std::lround(kRadius * std::cos(a)));
    const int v = y + static_cast<int>(std::lround(kRadius * std::sin(a)));
    const double value = smooth.at<float>(v, u);
    c1 += value * std::cos(a);
    s1 += value * std::sin(a);
    c2 += value * std::cos(2 * a);
    s2 += value * std::sin(2 * a);
    sum += value;
    sum_sq += value * value;
  }
  const double mean = sum / kSamples;
  const double variance = std::max(sum_sq / kSamples - mean * mean, 1e-9);
  const double first = 2.0 / kSamples * std::hypot(c1, s1);
  const double second = 2.0 / kSamples * std::hypot(c2, s2);
  const double centre_offset = std::abs(smooth.at<float>(y, x) - mean);
  return second >= kMinAmplitude && first <= 0.6 * second &&
         0.5 * second * second >= kMinFundamentalShare * variance && centre_offset <= 0.35 * second;
}

}  // namespace

int saddlePointCount(const cv::Mat& gray) {
  int scale = 1;
  cv::Mat smooth;
  downscaled(gray, kSaddleSearchMinSide, &scale).convertTo(smooth, CV_32F);
  cv::GaussianBlur(smooth, smooth, cv::Size(0, 0), 1.0);
  cv::Mat dxx, dyy, dxy;
  cv::Sobel(smooth, dxx, CV_32F, 2, 0, 3);
  cv::Sobel(smooth, dyy, CV_32F, 0, 2, 3);
  cv::Sobel(smooth, dxy, CV_32F, 1, 1, 3);
  // Negative Hessian determinant: large at a saddle (an X-junction), ~0 on an edge.
  const cv::Mat saddle = dxy.mul(dxy) - dxx.mul(dyy);
  cv::Mat local_max;
  cv::dilate(saddle, local_max, cv::Mat::ones(5, 5, CV_8U));
  // A loose floor (an ideal junction of 10 grey levels gives ~20): the ring test decides.
  constexpr float kMinSaddle = 4.0f;
  int count = 0;
  for (int y = 0; y < saddle.rows; ++y) {
    const float* s = saddle.ptr<float>(y);
    const float* m = local_max.ptr<float>(y);
    for (int x = 0; x < saddle.cols; ++x) {
      if (s[x] >= kMinSaddle && s[x] == m[x] && looksLikeXJunction(smooth, x, y)) ++count;
    }
  }
  return count;
}

int minSaddlePoints(const TargetSpec& target) {
  // Half the inner corners: slack for junctions blurred together or lost at the image border.
  return std::max(4, target.pointCount() / 2);
}

namespace {

// The point order of found corners (row-major, any of the grid's relabellings).
GridLabelling ordered(const std::vector<cv::Point2f>& corners, const cv::Mat& gray,
                      const TargetSpec& target, const DetectorOptions& options) {
  std::vector<Vector2d> points;
  for (const auto& c : corners) points.emplace_back(c.x, c.y);
  return canonicalGridOrder(points, target, options.ambiguity_margin_deg, &gray);
}

// The detection of a labelling, its corners checked (detector_junctions.cpp).
Detection checkedDetection(const GridLabelling& labelling, const cv::Mat& gray,
                           const TargetSpec& target) {
  Detection d = detectionOf(labelling);
  checkJunctions(gray, target, &d);
  return d;
}

Detection notFound(const TargetSpec& target, const std::string& why) {
  Detection d;
  d.failure = "target not found: no " + std::to_string(target.cols) + " x " +
              std::to_string(target.rows) + " chessboard (inner corners) " + why;
  return d;
}

}  // namespace

Detection detectChessboard(const cv::Mat& gray, const TargetSpec& target,
                           const DetectorOptions& options) {
  std::vector<cv::Point2f> corners;
  if (!options.coarse_to_fine) {
    if (!sectorSearch(gray, target, &corners)) return notFound(target, "in the image");
    return checkedDetection(ordered(corners, gray, target, options), gray, target);
  }
  int scale = 1;
  const cv::Mat quad_level = downscaled(gray, kQuadSearchMinSide, &scale);
  if (quadSearch(gray, quad_level, scale, target, &corners)) {
    const GridLabelling labelling = ordered(corners, gray, target, options);
    // A labelling that is no image of the layout goes on to the thorough search.
    if (labelling.ok || labelling.failure.find("ambiguous") != std::string::npos) {
      return checkedDetection(labelling, gray, target);
    }
  }
  const int junctions = saddlePointCount(gray);
  if (junctions < minSaddlePoints(target)) {
    return notFound(target, "(pre-check: " + std::to_string(junctions) +
                                " chessboard-like junctions, at least " +
                                std::to_string(minSaddlePoints(target)) + " needed)");
  }
  const bool found = (scale > 1 && quadSearch(gray, gray, 1, target, &corners)) ||
                     sectorSearch(gray, target, &corners);
  if (!found) return notFound(target, "in the image");
  return checkedDetection(ordered(corners, gray, target, options), gray, target);
}

}  // namespace pickcell::vision::internal
