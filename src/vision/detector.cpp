#include "vision/detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/transform.hpp"
#include "vision/detector_internal.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;

// A symmetry of the grid's index set, as a map from (row, col) to (row, col).
struct GridOp {
  const char* name;
  int (*row)(int i, int j, int rows, int cols);
  int (*col)(int i, int j, int rows, int cols);
};

constexpr GridOp kIdentity{"identity", [](int i, int, int, int) { return i; },
                           [](int, int j, int, int) { return j; }};
constexpr GridOp kRot180{"rot180", [](int i, int, int rows, int) { return rows - 1 - i; },
                         [](int, int j, int, int cols) { return cols - 1 - j; }};
constexpr GridOp kMirrorRows{"mirror_rows", [](int i, int, int rows, int) { return rows - 1 - i; },
                             [](int, int j, int, int) { return j; }};
constexpr GridOp kMirrorCols{"mirror_cols", [](int i, int, int, int) { return i; },
                             [](int, int j, int, int cols) { return cols - 1 - j; }};
// Square grids only (rows == cols).
constexpr GridOp kTranspose{"transpose", [](int, int j, int, int) { return j; },
                            [](int i, int, int, int) { return i; }};
constexpr GridOp kAntiTranspose{"anti_transpose",
                                [](int, int j, int, int cols) { return cols - 1 - j; },
                                [](int i, int, int rows, int) { return rows - 1 - i; }};
constexpr GridOp kRot90{"rot90", [](int, int j, int, int cols) { return cols - 1 - j; },
                        [](int i, int, int, int) { return i; }};
constexpr GridOp kRot270{"rot270", [](int, int j, int, int) { return j; },
                         [](int i, int, int rows, int) { return rows - 1 - i; }};

// Relabellings of a rows x cols index grid (the dihedral group of the rectangle, of the square
// when rows == cols). A grid detector's labelling is one of these applied to the true one; which
// of them also fit the layout (by homography) and keep its handedness decides the order.
std::vector<GridOp> gridRelabellings(const TargetSpec& target) {
  std::vector<GridOp> ops = {kIdentity, kRot180, kMirrorRows, kMirrorCols};
  if (target.rows == target.cols) {
    ops.insert(ops.end(), {kTranspose, kAntiTranspose, kRot90, kRot270});
  }
  return ops;
}

struct Candidate {
  std::vector<Vector2d> points;  // in objectPoints order
  double x_axis_angle_deg = 0;   // image angle of the board's x axis at the board centre
  double determinant = 0;        // handedness: > 0 for a board seen from its front
  double fit_max_px = 0;         // worst homography residual
  Eigen::Matrix3d homography = Eigen::Matrix3d::Identity();  // board (mm) -> image
};

Candidate evaluate(const std::vector<Vector2d>& ordered, const std::vector<Eigen::Vector3d>& obj) {
  Candidate c;
  c.points = ordered;
  std::vector<cv::Point2d> src;
  std::vector<cv::Point2d> dst;
  Vector2d centre = Vector2d::Zero();
  for (std::size_t k = 0; k < ordered.size(); ++k) {
    src.emplace_back(obj[k].x(), obj[k].y());
    dst.emplace_back(ordered[k].x(), ordered[k].y());
    centre += obj[k].head<2>();
  }
  centre /= static_cast<double>(ordered.size());
  const cv::Mat h_mat = cv::findHomography(src, dst, 0);
  if (h_mat.empty()) {
    c.fit_max_px = std::numeric_limits<double>::infinity();
    return c;
  }
  Eigen::Matrix3d h;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) h(r, k) = h_mat.at<double>(r, k);
  }
  c.homography = h;
  for (std::size_t k = 0; k < ordered.size(); ++k) {
    const Eigen::Vector3d p = h * Eigen::Vector3d(obj[k].x(), obj[k].y(), 1.0);
    c.fit_max_px = std::max(c.fit_max_px, (p.hnormalized() - ordered[k]).norm());
  }
  const Eigen::Vector3d q = h * Eigen::Vector3d(centre.x(), centre.y(), 1.0);
  const Vector2d uv = q.hnormalized();
  Eigen::Matrix2d jacobian;
  for (int k = 0; k < 2; ++k) {
    jacobian(0, k) = (h(0, k) - uv.x() * h(2, k)) / q.z();
    jacobian(1, k) = (h(1, k) - uv.y() * h(2, k)) / q.z();
  }
  c.determinant = jacobian.determinant();
  c.x_axis_angle_deg = geometry::radToDeg(std::atan2(jacobian(1, 0), jacobian(0, 0)));
  return c;
}

double minNeighbourDistance(const std::vector<Vector2d>& points, std::size_t k) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t m = 0; m < points.size(); ++m) {
    if (m != k) best = std::min(best, (points[m] - points[k]).norm());
  }
  return best;
}

std::string formatNumber(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f", value);
  return buffer;
}

Detection fromGrid(const detail::GridLabelling& labelling) {
  Detection d;
  if (!labelling.ok) {
    d.failure = labelling.failure;
    return d;
  }
  d.found = true;
  d.image_points = labelling.points;
  d.object_indices.resize(labelling.points.size());
  std::iota(d.object_indices.begin(), d.object_indices.end(), 0);
  return d;
}

cv::Ptr<cv::SimpleBlobDetector> makeBlobDetector(const cv::Mat& gray, int point_count, bool dark) {
  cv::SimpleBlobDetector::Params p;
  p.minThreshold = 20;
  p.maxThreshold = 240;
  p.thresholdStep = 10;
  p.minRepeatability = 2;
  p.minDistBetweenBlobs = 3;
  p.filterByColor = true;
  p.blobColor = dark ? 0 : 255;
  p.filterByArea = true;
  // About 3 px across: below that the centre cannot be refined anyway. The same at every pyramid
  // level, so a level passes smaller circles on to the finer levels.
  p.minArea = 8;
  // A feature cannot cover more than its share of the image.
  p.maxArea = static_cast<float>(gray.total()) / static_cast<float>(std::max(point_count, 1));
  p.filterByCircularity = true;
  p.minCircularity = 0.6f;  // ellipses up to ~65 degrees of tilt
  p.filterByInertia = true;
  p.minInertiaRatio = 0.15f;
  p.filterByConvexity = true;
  p.minConvexity = 0.85f;
  return cv::SimpleBlobDetector::create(p);
}

// Blob candidates of one polarity in `image`, cleaned for the grid search.
std::vector<cv::KeyPoint> circleCandidates(const cv::Mat& image, int point_count, bool dark) {
  std::vector<cv::KeyPoint> detected;
  makeBlobDetector(image, point_count, dark)->detect(image, detected);
  // At steep views the blob detector reports some circles twice, the second a few pixels off
  // (a separate group of thresholds); those extra candidates defeat the grid search. Two real
  // circles cannot lie within each other's radius: of such a pair, keep the larger blob.
  std::sort(detected.begin(), detected.end(),
            [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.size > b.size; });
  std::vector<cv::KeyPoint> keypoints;
  for (const auto& kp : detected) {
    const bool duplicate = std::any_of(keypoints.begin(), keypoints.end(), [&](const auto& kept) {
      return std::hypot(kp.pt.x - kept.pt.x, kp.pt.y - kept.pt.y) < 0.5 * kept.size;
    });
    if (!duplicate) keypoints.push_back(kp);
  }
  // The grid's circles are the majority and of similar size: drop blobs far from the median
  // size (board corners, background patches), which confuse the grid search.
  if (keypoints.size() > static_cast<std::size_t>(point_count)) {
    std::vector<float> sizes;
    for (const auto& kp : keypoints) sizes.push_back(kp.size);
    std::nth_element(sizes.begin(), sizes.begin() + static_cast<long>(sizes.size() / 2),
                     sizes.end());
    const float median = sizes[sizes.size() / 2];
    std::vector<cv::KeyPoint> kept;
    for (const auto& kp : keypoints) {
      if (kp.size > 0.4f * median && kp.size < 2.5f * median) kept.push_back(kp);
    }
    if (kept.size() >= static_cast<std::size_t>(point_count)) keypoints = kept;
  }
  return keypoints;
}

// The grid labellings findCirclesGrid makes of the candidates, cheapest finder first: the
// clustering finder takes a fraction of a millisecond, the default one ~10 ms for 63 points but
// copes better with stray candidates. `accept` decides whether a labelling is used; the next
// finder runs only when it is not.
template <typename Accept>
bool findGrid(const std::vector<cv::KeyPoint>& keypoints, const TargetSpec& target,
              const Accept& accept) {
  if (keypoints.size() < static_cast<std::size_t>(target.pointCount())) return false;
  const cv::Size pattern(target.cols, target.rows);
  const int base_flags = target.type == TargetType::kCirclesAsymmetric
                             ? cv::CALIB_CB_ASYMMETRIC_GRID
                             : cv::CALIB_CB_SYMMETRIC_GRID;
  std::vector<cv::Point2f> candidates;
  for (const auto& kp : keypoints) candidates.push_back(kp.pt);
  // With no blob detector, findCirclesGrid takes the candidate points themselves.
  for (const int extra : {static_cast<int>(cv::CALIB_CB_CLUSTERING), 0}) {
    std::vector<cv::Point2f> centres;
    const bool found = cv::findCirclesGrid(candidates, pattern, centres, base_flags | extra,
                                           nullptr, cv::CirclesGridFinderParameters());
    if (found && centres.size() == static_cast<std::size_t>(target.pointCount()) &&
        accept(centres)) {
      return true;
    }
  }
  return false;
}

// The number of 2x pyrDown levels above the full image searched first. The blob detector's cost
// goes with the pixel count (~130 ms at 1920 x 1200), so such an image is searched at 480 x 300
// first; circles too small there (minArea holds at every level: about 2-3 px across, i.e. ~8-10
// px at full resolution) are found on the finer levels.
int coarsestLevel(const cv::Mat& gray, const DetectorOptions& options) {
  constexpr int kMinLevelSide = 240;  // px: the smallest image side searched
  constexpr int kMaxLevels = 3;
  // The blob detector's own centres are only comparable at full resolution.
  if (options.refinement == CentreRefinement::kNone) return 0;
  const int limit = options.pyramid_levels >= 0 ? std::min(options.pyramid_levels, 8) : kMaxLevels;
  int level = 0;
  while (level < limit && (std::min(gray.cols, gray.rows) >> (level + 1)) >=
                              (options.pyramid_levels >= 0 ? 16 : kMinLevelSide)) {
    ++level;
  }
  return level;
}

bool isAmbiguous(const detail::GridLabelling& labelling) {
  return labelling.failure.find("ambiguous") != std::string::npos;
}

Detection detectCircles(const cv::Mat& gray, const TargetSpec& target,
                        const DetectorOptions& options) {
  std::vector<cv::Mat> pyramid = {gray};
  for (int level = 1; level <= coarsestLevel(gray, options); ++level) {
    cv::Mat down;
    cv::pyrDown(pyramid.back(), down);
    pyramid.push_back(down);
  }
  std::size_t best_blob_count = 0;  // at full resolution, for the failure message
  std::string order_failure;        // why the last grid found gave no order
  detail::GridLabelling result;
  // A grid found on a coarse level whose centres could not all be refined goes to full
  // resolution: an unrefined centre from a coarse level is off by up to a pixel.
  bool full_resolution_only = false;
  for (int level = static_cast<int>(pyramid.size()) - 1; level >= 0; --level) {
    if (full_resolution_only && level > 0) continue;
    const cv::Mat& image = pyramid[static_cast<std::size_t>(level)];
    // pyrDown's pixel (x, y) is centred on the finer level's pixel (2x, 2y).
    const double scale = static_cast<double>(1 << level);
    // Dark circles first (the usual print); light-on-dark when that fails.
    for (const bool dark : {true, false}) {
      const std::vector<cv::KeyPoint> keypoints =
          circleCandidates(image, target.pointCount(), dark);
      if (level == 0) best_blob_count = std::max(best_blob_count, keypoints.size());
      // Refines a labelling at full resolution and orders it; true when that settles the image.
      const auto accept = [&](const std::vector<cv::Point2f>& centres) {
        std::vector<Vector2d> coarse;
        std::vector<double> diameters;
        for (const auto& c : centres) {
          coarse.emplace_back(scale * c.x, scale * c.y);
          double best = std::numeric_limits<double>::infinity();
          double size = 0;
          for (const auto& kp : keypoints) {
            const double dist = std::hypot(kp.pt.x - c.x, kp.pt.y - c.y);
            if (dist < best) {
              best = dist;
              size = kp.size;
            }
          }
          diameters.push_back(best < 2.0 ? scale * size : 0.0);
        }
        // A labelling that is no image of the layout is dropped before the costly refinement.
        const detail::GridLabelling check =
            detail::canonicalGridOrder(coarse, target, options.ambiguity_margin_deg);
        if (!check.ok && !isAmbiguous(check)) {
          order_failure = check.failure;
          return false;
        }
        int unrefined = 0;
        const auto refined = detail::refineCircleCentres(gray, coarse, diameters, dark,
                                                         options.refinement, &unrefined);
        if (level > 0 && unrefined > 0) {
          full_resolution_only = true;
          return false;
        }
        result = detail::canonicalGridOrder(refined, target, options.ambiguity_margin_deg);
        // An ambiguous order is a property of the view, the same at every level.
        if (result.ok || isAmbiguous(result)) return true;
        order_failure = result.failure;
        return false;
      };
      if (findGrid(keypoints, target, accept)) {
        Detection d = fromGrid(result);
        d.search_level = level;
        return d;
      }
      if (full_resolution_only) break;
    }
  }
  Detection d;
  if (!order_failure.empty()) {
    d.failure = order_failure;
    return d;
  }
  d.failure = "target not found: " + std::to_string(best_blob_count) + " circle candidates for a " +
              std::to_string(target.cols) + " x " + std::to_string(target.rows) + " " +
              std::string(targetTypeName(target.type)) + " grid of " +
              std::to_string(target.pointCount()) + " circles (neither polarity formed the grid)";
  return d;
}

Detection detectChessboard(const cv::Mat& gray, const TargetSpec& target,
                           const DetectorOptions& options) {
  const cv::Size pattern(target.cols, target.rows);
  std::vector<cv::Point2f> corners;
  bool found = cv::findChessboardCornersSB(gray, pattern, corners,
                                           cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
  if (!found) {
    found = cv::findChessboardCornersSB(
        gray, pattern, corners,
        cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY | cv::CALIB_CB_EXHAUSTIVE);
  }
  if (!found || corners.size() != static_cast<std::size_t>(target.pointCount())) {
    Detection d;
    d.failure = "target not found: no " + std::to_string(target.cols) + " x " +
                std::to_string(target.rows) + " chessboard (inner corners) in the image";
    return d;
  }
  std::vector<Vector2d> points;
  for (const auto& c : corners) points.emplace_back(c.x, c.y);
  return fromGrid(detail::canonicalGridOrder(points, target, options.ambiguity_margin_deg, &gray));
}

}  // namespace

// Mean grey level of the chessboard square [x0, x0 + s] x [y0, y0 + s] (board mm), sampled on
// its inner half through the candidate's homography. NaN where it leaves the image.
double squareLevel(const cv::Mat& gray, const Eigen::Matrix3d& h, double x0, double y0, double s) {
  double sum = 0;
  int n = 0;
  for (int a = 0; a < 5; ++a) {
    for (int b = 0; b < 5; ++b) {
      const double x = x0 + s * (0.25 + 0.125 * a);
      const double y = y0 + s * (0.25 + 0.125 * b);
      const Vector2d uv = (h * Eigen::Vector3d(x, y, 1.0)).hnormalized();
      const int u = static_cast<int>(std::lround(uv.x()));
      const int v = static_cast<int>(std::lround(uv.y()));
      if (u < 0 || v < 0 || u >= gray.cols || v >= gray.rows) {
        return std::numeric_limits<double>::quiet_NaN();
      }
      sum += gray.at<std::uint8_t>(v, u);
      ++n;
    }
  }
  return sum / n;
}

// How much darker the square at object point 0's +x+y side is than its two neighbours; > 0 for
// the labelling that matches the printed board (that square dark, as the board's corner squares).
double firstSquareDarkness(const cv::Mat& gray, const Candidate& c, double s) {
  const double first = squareLevel(gray, c.homography, 0, 0, s);
  const double right = squareLevel(gray, c.homography, s, 0, s);
  const double below = squareLevel(gray, c.homography, 0, s, s);
  return 0.5 * (right + below) - first;
}

// +1 for dark squares on a light board, -1 for the inverse: the board's margin (a quarter square
// beyond the corner squares, where visible) is the paper colour. +1 when no margin is visible.
double chessboardPolarity(const cv::Mat& gray, const std::vector<Candidate>& candidates, double s) {
  double vote = 0;
  for (const auto& c : candidates) {
    const double margin = squareLevel(gray, c.homography, -1.4 * s, -1.4 * s, 0.3 * s);
    const double squares = 0.5 * (squareLevel(gray, c.homography, -s, -s, s) +
                                  squareLevel(gray, c.homography, 0, -s, s));
    if (std::isfinite(margin) && std::isfinite(squares)) vote += margin - squares;
  }
  return vote < -15.0 ? -1.0 : 1.0;
}

namespace detail {

namespace {

// findCirclesGrid groups an asymmetric grid with an even number of rows into the right rows but
// can return them in a wrong row order (pairs of rows swapped: no homography image of the
// layout). This rebuilds the labelling from the rows alone: points sorted along the rows, rows
// sorted across them, and the direction along the rows chosen so that row 0 starts half a step
// before row 1, as in the layout. The order rule then runs on the result as on any labelling.
std::vector<Vector2d> resortAsymmetricRows(const std::vector<Vector2d>& points, int rows,
                                           int cols) {
  std::vector<std::vector<Vector2d>> row_points(static_cast<std::size_t>(rows));
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      row_points[static_cast<std::size_t>(i)].push_back(
          points[static_cast<std::size_t>(i * cols + j)]);
    }
  }
  Vector2d along = Vector2d::Zero();
  for (auto& r : row_points) {
    Vector2d d = r.back() - r.front();
    if (along.squaredNorm() > 0 && d.dot(along) < 0) d = -d;
    along += d;
  }
  if (along.squaredNorm() == 0) return points;
  along.normalize();
  const Vector2d across(-along.y(), along.x());
  const auto mean = [](const std::vector<Vector2d>& r) {
    Vector2d m = Vector2d::Zero();
    for (const auto& p : r) m += p;
    return Vector2d(m / static_cast<double>(r.size()));
  };
  std::sort(row_points.begin(), row_points.end(), [&](const auto& a, const auto& b) {
    return mean(a).dot(across) < mean(b).dot(across);
  });
  // Row 0 starts before row 1 along the rows; else walk the rows the other way.
  const auto first_along = [&](const std::vector<Vector2d>& r, const Vector2d& dir) {
    double m = std::numeric_limits<double>::infinity();
    for (const auto& p : r) m = std::min(m, p.dot(dir));
    return m;
  };
  if (first_along(row_points[0], along) > first_along(row_points[1], along)) along = -along;
  std::vector<Vector2d> out;
  for (auto& r : row_points) {
    std::sort(r.begin(), r.end(),
              [&](const auto& a, const auto& b) { return a.dot(along) < b.dot(along); });
    out.insert(out.end(), r.begin(), r.end());
  }
  return out;
}

GridLabelling orderFromLabelling(const std::vector<Vector2d>& points, const TargetSpec& target,
                                 double ambiguity_margin_deg, const cv::Mat* gray) {
  GridLabelling out;
  const int rows = target.rows;
  const int cols = target.cols;
  if (points.size() != static_cast<std::size_t>(rows * cols) || rows < 2 || cols < 2) {
    out.failure = "internal: grid of " + std::to_string(points.size()) + " points for " +
                  std::to_string(rows) + " x " + std::to_string(cols);
    return out;
  }
  const auto obj = objectPoints(target);
  std::vector<Candidate> proper;  // candidates seen from the board's front
  double spacing_px = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < points.size(); ++k) {
    spacing_px = std::min(spacing_px, minNeighbourDistance(points, k));
  }
  double best_fit = std::numeric_limits<double>::infinity();
  for (const auto& op : gridRelabellings(target)) {
    std::vector<Vector2d> ordered(points.size());
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) {
        const int src = op.row(i, j, rows, cols) * cols + op.col(i, j, rows, cols);
        ordered[static_cast<std::size_t>(i * cols + j)] = points[static_cast<std::size_t>(src)];
      }
    }
    Candidate c = evaluate(ordered, obj);
    best_fit = std::min(best_fit, c.fit_max_px);
    // Not a symmetry of this layout (e.g. the mirror of an asymmetric grid): points and object
    // points are not related by a homography.
    if (!(c.fit_max_px <= 0.25 * spacing_px)) continue;
    // Mirrors flip the handedness of the imaged axes; the true labelling keeps it.
    if (c.determinant > 0) proper.push_back(std::move(c));
  }
  if (!std::isfinite(best_fit) || best_fit > 0.25 * spacing_px) {
    out.failure = "target not found: the detected points do not form the " +
                  std::string(targetTypeName(target.type)) + " layout (homography residual " +
                  formatNumber(best_fit) + " px)";
    return out;
  }
  if (proper.empty()) {
    out.failure = "target not found: the points are imaged mirrored (board seen from behind?)";
    return out;
  }
  auto closest = std::min_element(proper.begin(), proper.end(), [](const auto& a, const auto& b) {
    return std::abs(a.x_axis_angle_deg) < std::abs(b.x_axis_angle_deg);
  });
  // A chessboard with rows + cols odd is not colour-symmetric under its 180-degree rotation: the
  // square colours pick the labelling when they are clear (both candidates disagree by a margin).
  if (gray != nullptr && target.type == TargetType::kChessboard && proper.size() == 2 &&
      (rows + cols) % 2 == 1) {
    const double polarity = chessboardPolarity(*gray, proper, target.spacing_mm);
    const double d0 = polarity * firstSquareDarkness(*gray, proper[0], target.spacing_mm);
    const double d1 = polarity * firstSquareDarkness(*gray, proper[1], target.spacing_mm);
    constexpr double kClearContrast = 15.0;  // grey levels
    if (std::isfinite(d0) && std::isfinite(d1) &&
        std::min(std::abs(d0), std::abs(d1)) > kClearContrast && (d0 > 0) != (d1 > 0)) {
      out.ok = true;
      out.points = std::move(d0 > 0 ? proper[0].points : proper[1].points);
      return out;
    }
  }
  if (proper.size() > 1) {
    // The proper candidates are rotations of each other by 360 / n degrees; they tie half-way.
    const double tie_deg = 180.0 / static_cast<double>(proper.size());
    const double angle = std::abs(closest->x_axis_angle_deg);
    if (angle > tie_deg - ambiguity_margin_deg) {
      out.failure = "ambiguous point order (board x axis at " +
                    formatNumber(closest->x_axis_angle_deg) + " deg from image right; this " +
                    std::string(targetTypeName(target.type)) + " is " +
                    std::to_string(proper.size()) + "-fold symmetric, so it must be within " +
                    formatNumber(tie_deg - ambiguity_margin_deg) + " deg of image right)";
      return out;
    }
  }
  out.ok = true;
  out.points = std::move(closest->points);
  return out;
}

}  // namespace

GridLabelling canonicalGridOrder(const std::vector<Vector2d>& points, const TargetSpec& target,
                                 double ambiguity_margin_deg, const cv::Mat* gray) {
  GridLabelling out = orderFromLabelling(points, target, ambiguity_margin_deg, gray);
  if (!out.ok && target.type == TargetType::kCirclesAsymmetric &&
      out.failure.find("do not form") != std::string::npos &&
      points.size() == static_cast<std::size_t>(target.pointCount())) {
    GridLabelling retry = orderFromLabelling(resortAsymmetricRows(points, target.rows, target.cols),
                                             target, ambiguity_margin_deg, gray);
    if (retry.ok || retry.failure.find("do not form") == std::string::npos) return retry;
  }
  return out;
}

}  // namespace detail

Detection detectTarget(const cv::Mat& gray, const TargetSpec& target) {
  return detectTarget(gray, target, DetectorOptions());
}

Detection detectTarget(const cv::Mat& gray, const TargetSpec& target,
                       const DetectorOptions& options) {
  Detection d;
  if (gray.empty() || gray.type() != CV_8UC1) {
    d.failure =
        "image is empty or not 8-bit single-channel (type " + std::to_string(gray.type()) + ")";
    return d;
  }
  if (target.type != TargetType::kAprilTag && (target.rows < 2 || target.cols < 2)) {
    d.failure = "target has " + std::to_string(target.rows) + " x " + std::to_string(target.cols) +
                " points; at least 2 x 2 needed";
    return d;
  }
  switch (target.type) {
    case TargetType::kCirclesAsymmetric:
    case TargetType::kCirclesSymmetric:
      return detectCircles(gray, target, options);
    case TargetType::kChessboard:
      return detectChessboard(gray, target, options);
    case TargetType::kAprilTag:
      return detail::detectAprilTags(gray, target);
  }
  d.failure = "unknown target type";
  return d;
}

}  // namespace pickcell::vision
