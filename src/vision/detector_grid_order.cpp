// The order rule of detector.hpp: a grid detector's labelling of the points, brought into
// objectPoints() order.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "geometry/transform.hpp"
#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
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
  LayoutFit fit;                 // the local layout check (detector_layout.cpp)
  Eigen::Matrix3d corner_homography = Eigen::Matrix3d::Identity();  // near object point 0
};

// The candidate's fit to the layout and its imaged axes. The axes come from a homography over
// the whole board (its Jacobian at the board centre, which lens distortion barely tilts); whether
// the labelling is an image of the layout at all is decided locally (localLayoutFit), since that
// global homography leaves pixels of residual on a distorted image.
Candidate evaluate(const std::vector<Vector2d>& ordered, const std::vector<Eigen::Vector3d>& obj,
                   int rows, int cols) {
  Candidate c;
  c.points = ordered;
  c.fit = localLayoutFit(ordered, obj, rows, cols);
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
    c.fit.worst_ratio = std::numeric_limits<double>::infinity();
    return c;
  }
  Eigen::Matrix3d h;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) h(r, k) = h_mat.at<double>(r, k);
  }
  c.corner_homography = cornerHomography(ordered, obj, rows, cols, h);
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

std::string formatNumber(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f", value);
  return buffer;
}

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
  const double first = squareLevel(gray, c.corner_homography, 0, 0, s);
  const double right = squareLevel(gray, c.corner_homography, s, 0, s);
  const double below = squareLevel(gray, c.corner_homography, 0, s, s);
  return 0.5 * (right + below) - first;
}

// +1 for dark squares on a light board, -1 for the inverse: the board's margin (a quarter square
// beyond the corner squares, where visible) is the paper colour. +1 when no margin is visible.
double chessboardPolarity(const cv::Mat& gray, const std::vector<Candidate>& candidates, double s) {
  double vote = 0;
  for (const auto& c : candidates) {
    const Eigen::Matrix3d& h = c.corner_homography;
    const double margin = squareLevel(gray, h, -1.4 * s, -1.4 * s, 0.3 * s);
    const double squares = 0.5 * (squareLevel(gray, h, -s, -s, s) + squareLevel(gray, h, 0, -s, s));
    if (std::isfinite(margin) && std::isfinite(squares)) vote += margin - squares;
  }
  return vote < -15.0 ? -1.0 : 1.0;
}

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

std::string layoutFailure(const TargetSpec& target, const LayoutFit& fit) {
  const int wr = std::min(target.rows, 3);
  const int wc = std::min(target.cols, 3);
  return "target not found: the detected points do not form the " +
         std::string(targetTypeName(target.type)) + " layout (local homography residual " +
         formatNumber(fit.worst_px) + " px, " + formatNumber(100.0 * fit.worst_ratio) +
         "% of the spacing, in the " + std::to_string(wr) + " x " + std::to_string(wc) +
         " points at row " + std::to_string(fit.row) + ", column " + std::to_string(fit.col) +
         "; at most " + formatNumber(100.0 * kMaxLocalLayoutRatio) + "% fits the layout)";
}

std::vector<Vector2d> relabelled(const std::vector<Vector2d>& points, const GridOp& op, int rows,
                                 int cols) {
  std::vector<Vector2d> ordered(points.size());
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const int src = op.row(i, j, rows, cols) * cols + op.col(i, j, rows, cols);
      ordered[static_cast<std::size_t>(i * cols + j)] = points[static_cast<std::size_t>(src)];
    }
  }
  return ordered;
}

// The relabellings of `points` that are images of the layout (localLayoutFit within
// kMaxLocalLayoutRatio) seen from the board's front. `best_fit` gets the best fit of all.
std::vector<Candidate> properCandidates(const std::vector<Vector2d>& points,
                                        const TargetSpec& target, LayoutFit* best_fit) {
  const auto obj = objectPoints(target);
  std::vector<Candidate> proper;
  best_fit->worst_ratio = std::numeric_limits<double>::infinity();
  for (const auto& op : gridRelabellings(target)) {
    Candidate c =
        evaluate(relabelled(points, op, target.rows, target.cols), obj, target.rows, target.cols);
    if (c.fit.worst_ratio < best_fit->worst_ratio) *best_fit = c.fit;
    // Not a symmetry of this layout (e.g. the mirror of an asymmetric grid): points and object
    // points are not related by a homography, not even locally.
    if (!(c.fit.worst_ratio <= kMaxLocalLayoutRatio)) continue;
    // Mirrors flip the handedness of the imaged axes; the true labelling keeps it.
    if (c.determinant > 0) proper.push_back(std::move(c));
  }
  return proper;
}

// A chessboard with rows + cols odd is not colour-symmetric under its 180-degree rotation: the
// square colours pick the labelling when they are clear (both candidates disagree by a margin).
// The index of that candidate in `proper`; nullopt when the colours do not decide.
std::optional<std::size_t> labellingByColour(const cv::Mat* gray, const TargetSpec& target,
                                             const std::vector<Candidate>& proper) {
  if (gray == nullptr || target.type != TargetType::kChessboard || proper.size() != 2 ||
      (target.rows + target.cols) % 2 != 1) {
    return std::nullopt;
  }
  const double polarity = chessboardPolarity(*gray, proper, target.spacing_mm);
  const double d0 = polarity * firstSquareDarkness(*gray, proper[0], target.spacing_mm);
  const double d1 = polarity * firstSquareDarkness(*gray, proper[1], target.spacing_mm);
  constexpr double kClearContrast = 15.0;  // grey levels
  if (std::isfinite(d0) && std::isfinite(d1) &&
      std::min(std::abs(d0), std::abs(d1)) > kClearContrast && (d0 > 0) != (d1 > 0)) {
    return d0 > 0 ? 0 : 1;
  }
  return std::nullopt;
}

// Why the candidate closest to image right cannot be told from its rotations (empty when it
// can). The `proper_count` proper candidates are rotations of each other by 360 / n degrees;
// they tie half-way.
std::string ambiguityFailure(const Candidate& closest, std::size_t proper_count,
                             const TargetSpec& target, double ambiguity_margin_deg) {
  if (proper_count <= 1) return {};
  const double tie_deg = 180.0 / static_cast<double>(proper_count);
  const double angle = std::abs(closest.x_axis_angle_deg);
  if (!(angle > tie_deg - ambiguity_margin_deg)) return {};
  return "ambiguous point order (board x axis at " + formatNumber(closest.x_axis_angle_deg) +
         " deg from image right; this " + std::string(targetTypeName(target.type)) + " is " +
         std::to_string(proper_count) + "-fold symmetric, so it must be within " +
         formatNumber(tie_deg - ambiguity_margin_deg) + " deg of image right)";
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
  LayoutFit best_fit;
  std::vector<Candidate> proper = properCandidates(points, target, &best_fit);
  if (!(best_fit.worst_ratio <= kMaxLocalLayoutRatio)) {
    out.failure = layoutFailure(target, best_fit);
    return out;
  }
  if (proper.empty()) {
    out.failure = "target not found: the points are imaged mirrored (board seen from behind?)";
    return out;
  }
  if (const auto by_colour = labellingByColour(gray, target, proper)) {
    out.ok = true;
    out.points = std::move(proper[*by_colour].points);
    return out;
  }
  auto closest = std::min_element(proper.begin(), proper.end(), [](const auto& a, const auto& b) {
    return std::abs(a.x_axis_angle_deg) < std::abs(b.x_axis_angle_deg);
  });
  out.failure = ambiguityFailure(*closest, proper.size(), target, ambiguity_margin_deg);
  if (!out.failure.empty()) return out;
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

}  // namespace pickcell::vision::internal
