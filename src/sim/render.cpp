#include "sim/render.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/render_internal.hpp"
#include "sim/render_texture.hpp"

namespace pickcell::sim {

using vision::CameraIntrinsics;
using vision::TargetSpec;
using vision::TargetType;
namespace {

// Saturating round-to-nearest; clamped later, so huge values only need to stay huge.
int roundToInt(double value) {
  return static_cast<int>(std::clamp(std::floor(value + 0.5), -1e9, 1e9));
}

enum Region : int { kBackground = 0, kBoard = 1, kFeature = 2 };

double defaultMargin(const TargetSpec& target, const RenderOptions& options) {
  return options.margin_mm >= 0 ? options.margin_mm : target.spacing_mm;
}

void validateTarget(const TargetSpec& target) {
  const std::string name(targetTypeName(target.type));
  if (target.type == TargetType::kAprilTag) {
    throw std::invalid_argument(
        "type apriltag cannot be rendered; pickcell's renderer draws circle grids, chessboards "
        "and ChArUco boards");
  }
  if (internal::isTextured(target)) internal::validateTexturedTarget(target);
  if (target.rows < 1 || target.cols < 1) {
    throw std::invalid_argument("renderTarget: " + name + " needs rows >= 1 and cols >= 1, got " +
                                std::to_string(target.rows) + " x " + std::to_string(target.cols));
  }
  if (!(target.spacing_mm > 0) || !std::isfinite(target.spacing_mm)) {
    throw std::invalid_argument("renderTarget: spacing_mm must be > 0, got " +
                                std::to_string(target.spacing_mm));
  }
  if (target.type != TargetType::kChessboard && !internal::isTextured(target) &&
      (!(target.diameter_mm > 0) || !std::isfinite(target.diameter_mm))) {
    throw std::invalid_argument("renderTarget: diameter_mm must be > 0 for " + name + ", got " +
                                std::to_string(target.diameter_mm));
  }
}

// Which region a board-plane point is in, a lower bound on its distance to any region boundary
// (the "clearance": a footprint that fits inside it is uniform) and which boundary primitive
// (a circle, a board edge, a chessboard line) is the nearest, so that an edge crossing a small
// cell can be cut analytically when all its corners see the same primitive.
struct Hit {
  int region = 0;
  double clearance = 0;
  int primitive = -1;  // -1: none or a point-like boundary (corners): never cut analytically
};

class BoardModel {
 public:
  BoardModel(const TargetSpec& target, const RenderOptions& options)
      : type_(target.type),
        rows_(target.rows),
        cols_(target.cols),
        spacing_(target.spacing_mm),
        radius_(target.diameter_mm / 2.0),
        rect_(boardRectangle(target, options)) {}

  Hit classify(double x, double y) const {
    const double dx_min = x - rect_.x_min, dx_max = rect_.x_max - x;
    const double dy_min = y - rect_.y_min, dy_max = rect_.y_max - y;
    if (dx_min < 0 || dx_max < 0 || dy_min < 0 || dy_max < 0) {
      const double ox = std::max({-dx_min, -dx_max, 0.0});
      const double oy = std::max({-dy_min, -dy_max, 0.0});
      int primitive = -1;
      if (oy == 0) primitive = dx_min < 0 ? kEdgeXMin : kEdgeXMax;
      if (ox == 0) primitive = dy_min < 0 ? kEdgeYMin : kEdgeYMax;
      return {kBackground, std::sqrt(ox * ox + oy * oy), primitive};
    }
    Hit edge{kBoard, dx_min, kEdgeXMin};
    if (dx_max < edge.clearance) edge = {kBoard, dx_max, kEdgeXMax};
    if (dy_min < edge.clearance) edge = {kBoard, dy_min, kEdgeYMin};
    if (dy_max < edge.clearance) edge = {kBoard, dy_max, kEdgeYMax};
    switch (type_) {
      case TargetType::kCirclesAsymmetric:
      case TargetType::kCirclesSymmetric:
        return classifyCircles(x, y, edge);
      default:
        return classifyChessboard(x, y, edge);
    }
  }

 private:
  static constexpr int kEdgeXMin = 1 << 20, kEdgeXMax = kEdgeXMin + 1, kEdgeYMin = kEdgeXMin + 2,
                       kEdgeYMax = kEdgeXMin + 3;
  static constexpr int kLineX = 1 << 21, kLineY = 1 << 22;  // + line index + 1

  Hit classifyCircles(double x, double y, const Hit& edge) const {
    double best = std::numeric_limits<double>::infinity();  // squared distance, nearest centre
    int nearest = -1;
    const int i0 = std::clamp(roundToInt(y / spacing_), 0, rows_ - 1);
    const bool asymmetric = type_ == TargetType::kCirclesAsymmetric;
    // Asymmetric rows are one spacing apart with circles two spacings apart along a row, so the
    // nearest centre is in the nearest row or a neighbour; symmetric grids separate per axis.
    const int i_first = asymmetric ? std::max(0, i0 - 1) : i0;
    const int i_last = asymmetric ? std::min(rows_ - 1, i0 + 1) : i0;
    for (int i = i_first; i <= i_last; ++i) {
      const double shift = asymmetric ? (i % 2) : 0.0;
      const double step = asymmetric ? 2.0 : 1.0;
      const int j = std::clamp(roundToInt((x / spacing_ - shift) / step), 0, cols_ - 1);
      const double dx = x - (step * j + shift) * spacing_;
      const double dy = y - i * spacing_;
      const double d2 = dx * dx + dy * dy;
      if (d2 < best) {
        best = d2;
        nearest = i * cols_ + j;
      }
    }
    best = std::sqrt(best);
    const Hit circle{best < radius_ ? kFeature : kBoard, std::abs(best - radius_), nearest};
    if (circle.clearance <= edge.clearance) return circle;
    return {circle.region, edge.clearance, edge.primitive};
  }

  Hit classifyChessboard(double x, double y, const Hit& edge) const {
    // Squares cover [-s, cols * s] x [-s, rows * s]; inner corners at multiples of s.
    const double qx0 = -spacing_, qx1 = cols_ * spacing_;
    const double qy0 = -spacing_, qy1 = rows_ * spacing_;
    Hit hit;
    if (x < qx0 || x > qx1 || y < qy0 || y > qy1) {
      const double ox = std::max({qx0 - x, x - qx1, 0.0});
      const double oy = std::max({qy0 - y, y - qy1, 0.0});
      int primitive = -1;
      if (oy == 0) primitive = kLineX + (x < qx0 ? 0 : cols_ + 1);
      if (ox == 0) primitive = kLineY + (y < qy0 ? 0 : rows_ + 1);
      hit = {kBoard, std::sqrt(ox * ox + oy * oy), primitive};
    } else {
      const double fx = x / spacing_;
      const double fy = y / spacing_;
      const double kx = std::round(fx);
      const double ky = std::round(fy);
      const double line_x = std::abs(fx - kx) * spacing_;
      const double line_y = std::abs(fy - ky) * spacing_;
      const long a = static_cast<long>(std::floor(fx)) + 1;
      const long b = static_cast<long>(std::floor(fy)) + 1;
      // The square at the board's first corner (a = b = 0) is dark.
      const int region = ((a + b) % 2 == 0) ? kFeature : kBoard;
      hit = line_x <= line_y ? Hit{region, line_x, kLineX + static_cast<int>(kx) + 1}
                             : Hit{region, line_y, kLineY + static_cast<int>(ky) + 1};
    }
    if (hit.clearance <= edge.clearance) return hit;
    return {hit.region, edge.clearance, edge.primitive};
  }

  TargetType type_;
  int rows_;
  int cols_;
  double spacing_;
  double radius_;
  BoardRectangle rect_;
};

// Fraction of the unit square where the bilinear interpolation of the corner values is > 0,
// with the boundary taken as straight between its crossings of the square's sides. Exact for a
// straight edge; a sub-pixel cell makes a curved edge straight to far below 1e-3 px.
double positiveFraction(double f00, double f10, double f11, double f01) {
  const std::array<Eigen::Vector2d, 4> square = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0),
                                                 Eigen::Vector2d(1, 1), Eigen::Vector2d(0, 1)};
  const std::array<double, 4> f = {f00, f10, f11, f01};
  std::array<Eigen::Vector2d, 8> polygon;
  int count = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    const std::size_t next = (k + 1) % 4;
    if (f[k] > 0) polygon[static_cast<std::size_t>(count++)] = square[k];
    if ((f[k] > 0) != (f[next] > 0)) {
      const double t = f[k] / (f[k] - f[next]);
      polygon[static_cast<std::size_t>(count++)] = square[k] + t * (square[next] - square[k]);
    }
  }
  double area2 = 0;
  for (int k = 0; k < count; ++k) {
    const auto& p = polygon[static_cast<std::size_t>(k)];
    const auto& q = polygon[static_cast<std::size_t>((k + 1) % count)];
    area2 += p.x() * q.y() - q.x() * p.y();
  }
  return std::clamp(area2 / 2, 0.0, 1.0);
}

// SplitMix64 finaliser: decorrelates per-row noise seeds derived from one draw of the caller's rng.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

void validateOptions(const RenderOptions& options) {
  if (options.supersampling < 1 || options.supersampling > 32) {
    throw std::invalid_argument("renderTarget: supersampling must be in [1, 32], got " +
                                std::to_string(options.supersampling));
  }
  if (!std::isfinite(options.blur_sigma_px) || !std::isfinite(options.noise_sigma) ||
      !std::isfinite(options.margin_mm)) {
    throw std::invalid_argument("renderTarget: blur, noise and margin must be finite numbers");
  }
}

// Point samples of a junction cell (chessboard corner, board corner): an N-rooks pattern, one
// sample per sub-row and sub-column, offsets in [0, 1) across the cell.
struct RookPattern {
  static constexpr int kSide = 4;
  std::array<double, kSide * kSide> x{};
  std::array<double, kSide * kSide> y{};

  RookPattern() {
    for (int i = 0; i < kSide; ++i) {
      for (int j = 0; j < kSide; ++j) {
        const auto k = static_cast<std::size_t>(i * kSide + j);
        constexpr double kCount = kSide * kSide;
        x[k] = (i * kSide + j + 0.5) / kCount;
        y[k] = (j * kSide + i + 0.5) / kCount;
      }
    }
  }
};

// The board classification at the four corners of one cell of an edge pixel's lattice.
struct CellCorners {
  const Hit& h00;
  const Hit& h10;
  const Hit& h01;
  const Hit& h11;
};

// Area-weighted level of a cell whose corners all see one region, or two regions on either side
// of one boundary primitive (cut analytically along it). nullopt for anything else (a junction).
std::optional<double> cellLevelFromCorners(const CellCorners& c,
                                           const std::array<float, 3>& levels) {
  const int r0 = c.h00.region;
  if (c.h10.region == r0 && c.h01.region == r0 && c.h11.region == r0) return levels[r0];
  int r1 = -1;
  bool two_regions = true;
  for (const Hit* h : {&c.h10, &c.h01, &c.h11}) {
    if (h->region == r0) continue;
    if (r1 < 0) r1 = h->region;
    two_regions = two_regions && h->region == r1;
  }
  const int primitive = c.h00.primitive;
  if (!two_regions || primitive < 0 || c.h10.primitive != primitive ||
      c.h01.primitive != primitive || c.h11.primitive != primitive) {
    return std::nullopt;
  }
  // Signed distance to the one boundary, positive on r0's side.
  auto signedDistance = [r0](const Hit& h) { return h.region == r0 ? h.clearance : -h.clearance; };
  const double f = positiveFraction(signedDistance(c.h00), signedDistance(c.h10),
                                    signedDistance(c.h11), signedDistance(c.h01));
  return f * levels[r0] + (1 - f) * levels[r1];
}

// An edge pixel (u, v) with the corner grid's rays at its corners, the starts for its exact rays.
struct EdgePixel {
  int u = 0;
  int v = 0;
  Eigen::Vector2d c00, c10, c01, c11;
};

// Renders the noise-free, unblurred grey levels of one frame, a band of rows at a time.
class FrameRenderer {
 public:
  FrameRenderer(const PixelRayGrid& rays, const TargetSpec& target,
                const geometry::Transform& camera_T_target, const RenderOptions& options)
      : rays_(rays),
        camera_(rays.camera()),
        board_(target, options),
        plane_(camera_T_target),
        params_(internal::jetParameters(rays.camera())),
        n_(options.supersampling) {
    levels_ = {static_cast<float>(options.background), static_cast<float>(options.board),
               static_cast<float>(options.feature)};
    if (options.light_on_dark) std::swap(levels_[kBoard], levels_[kFeature]);
  }

  void renderRows(const cv::Range& range, cv::Mat* image) const {
    const int width = camera_.width;
    // Board-plane points of two consecutive rows of pixel corners.
    std::vector<double> upper(2 * static_cast<std::size_t>(width + 1));
    std::vector<double> lower(upper.size());
    std::vector<Hit> lattice(static_cast<std::size_t>((n_ + 1) * (n_ + 1)));
    cornerRow(range.start, &upper);
    for (int v = range.start; v < range.end; ++v) {
      cornerRow(v + 1, &lower);
      auto* row = image->ptr<float>(v);
      for (int u = 0; u < width; ++u) row[u] = pixelLevel(u, v, upper, lower, &lattice);
      std::swap(upper, lower);
    }
  }

 private:
  // Board-plane points (x, y pairs; NaN where the ray misses the plane) of pixel corner row v.
  void cornerRow(int v, std::vector<double>* out) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int u = 0; u <= camera_.width; ++u) {
      const Eigen::Vector2f c = rays_.corner(u, v);
      double bx = nan;
      double by = nan;
      if (!c.allFinite() || !plane_.intersect(c.x(), c.y(), &bx, &by)) bx = by = nan;
      (*out)[2 * static_cast<std::size_t>(u)] = bx;
      (*out)[2 * static_cast<std::size_t>(u) + 1] = by;
    }
  }

  float pixelLevel(int u, int v, const std::vector<double>& upper, const std::vector<double>& lower,
                   std::vector<Hit>* lattice) const {
    const auto i0 = 2 * static_cast<std::size_t>(u);
    const auto i1 = i0 + 2;
    const double px[4] = {upper[i0], upper[i1], lower[i0], lower[i1]};
    const double py[4] = {upper[i0 + 1], upper[i1 + 1], lower[i0 + 1], lower[i1 + 1]};
    int valid = 0;
    for (int k = 0; k < 4; ++k) valid += std::isfinite(px[k]) ? 1 : 0;
    // No corner ray meets the plane: the horizon is not in this pixel, all background.
    if (valid == 0) return levels_[kBackground];
    if (valid == 4) {
      if (const auto region = uniformRegion(px, py)) return levels_[*region];
    }
    const EdgePixel pixel{u,
                          v,
                          rays_.corner(u, v).cast<double>(),
                          rays_.corner(u + 1, v).cast<double>(),
                          rays_.corner(u, v + 1).cast<double>(),
                          rays_.corner(u + 1, v + 1).cast<double>()};
    return edgePixelLevel(pixel, lattice);
  }

  // The region of a pixel whose footprint (corners px, py on the board) lies inside one region;
  // nullopt when it may straddle a boundary.
  std::optional<int> uniformRegion(const double px[4], const double py[4]) const {
    const double mx = 0.25 * (px[0] + px[1] + px[2] + px[3]);
    const double my = 0.25 * (py[0] + py[1] + py[2] + py[3]);
    double radius2 = 0;
    for (int k = 0; k < 4; ++k) {
      radius2 = std::max(radius2, (px[k] - mx) * (px[k] - mx) + (py[k] - my) * (py[k] - my));
    }
    const double radius = std::sqrt(radius2);
    const Hit hit = board_.classify(mx, my);
    // 2 % slack covers the slight bending of pixel edges by the distortion and the grid's float
    // rounding; any doubt only costs the finer path.
    if (hit.clearance > radius * 1.02 + 1e-9) return hit.region;
    return std::nullopt;
  }

  // Edge pixels are cut into n x n cells. A cell whose corners all see the same boundary
  // primitive is cut analytically along it; one at a junction is point-sampled (RookPattern).
  float edgePixelLevel(const EdgePixel& pixel, std::vector<Hit>* lattice) const {
    const int n = n_;
    const auto at = [n](int a, int b) { return static_cast<std::size_t>(b * (n + 1) + a); };
    for (int b = 0; b <= n; ++b) {
      for (int a = 0; a <= n; ++a) {
        (*lattice)[at(a, b)] =
            sample(pixel, static_cast<double>(a) / n, static_cast<double>(b) / n);
      }
    }
    const std::vector<Hit>& hits = *lattice;
    double sum = 0;
    for (int b = 0; b < n; ++b) {
      for (int a = 0; a < n; ++a) {
        const CellCorners corners{hits[at(a, b)], hits[at(a + 1, b)], hits[at(a, b + 1)],
                                  hits[at(a + 1, b + 1)]};
        const std::optional<double> level = cellLevelFromCorners(corners, levels_);
        sum += level ? *level : junctionCellLevel(pixel, a, b);
      }
    }
    return static_cast<float>(sum / (n * n));
  }

  double junctionCellLevel(const EdgePixel& pixel, int a, int b) const {
    double cell = 0;
    for (std::size_t k = 0; k < rooks_.x.size(); ++k) {
      cell += levels_[sample(pixel, (a + rooks_.x[k]) / n_, (b + rooks_.y[k]) / n_).region];
    }
    return cell / static_cast<double>(rooks_.x.size());
  }

  // Classification of the exact ray through (a, b) in [0, 1]^2 across the pixel.
  Hit sample(const EdgePixel& p, double a, double b) const {
    const double xd = (p.u - 0.5 + a - camera_.cx) / camera_.fx;
    const double yd = (p.v - 0.5 + b - camera_.cy) / camera_.fy;
    Eigen::Vector2d xy =
        (1 - b) * ((1 - a) * p.c00 + a * p.c10) + b * ((1 - a) * p.c01 + a * p.c11);
    if (!xy.allFinite()) xy = {xd, yd};
    double bx = 0;
    double by = 0;
    if (internal::invertDistortion(params_, xd, yd, &xy) &&
        plane_.intersect(xy.x(), xy.y(), &bx, &by)) {
      return board_.classify(bx, by);
    }
    return Hit{kBackground, 0.0, -1};
  }

  const PixelRayGrid& rays_;
  const CameraIntrinsics& camera_;
  const BoardModel board_;
  const internal::BoardPlane plane_;
  const std::array<internal::Jet2, 9> params_;
  const int n_;
  const RookPattern rooks_;
  std::array<float, 3> levels_{};
};

// Additive Gaussian noise. One generator per row, seeded from a single draw: the same image for
// any thread count.
void addNoise(double noise_sigma, std::uint64_t seed, cv::Mat* image) {
  const auto sigma = static_cast<float>(noise_sigma);
  const int width = image->cols;
  cv::parallel_for_(cv::Range(0, image->rows), [&](const cv::Range& range) {
    for (int v = range.start; v < range.end; ++v) {
      std::mt19937_64 row_rng(mix64(seed ^ mix64(static_cast<std::uint64_t>(v))));
      auto* row = image->ptr<float>(v);
      // Marsaglia's polar method, two normals from one 64-bit draw: 24-bit uniforms are ample for
      // noise that is rounded to grey levels, and it halves the frame's noise cost.
      for (int u = 0; u < width;) {
        const std::uint64_t r = row_rng();
        constexpr float kScale = 2.0f / 16777216.0f;
        const float a = static_cast<float>(r >> 40) * kScale - 1.0f;
        const float b = static_cast<float>((r >> 8) & 0xFFFFFFu) * kScale - 1.0f;
        const float s = a * a + b * b;
        if (s >= 1.0f || s == 0.0f) continue;
        const float m = sigma * std::sqrt(-2.0f * std::log(s) / s);
        row[u++] += a * m;
        if (u < width) row[u++] += b * m;
      }
    }
  });
}

}  // namespace

BoardRectangle boardRectangle(const TargetSpec& target, const RenderOptions& options) {
  validateTarget(target);
  const double s = target.spacing_mm;
  const double margin = defaultMargin(target, options);
  BoardRectangle r;
  switch (target.type) {
    case TargetType::kCirclesAsymmetric:
    case TargetType::kCirclesSymmetric: {
      const double extent = margin + target.diameter_mm / 2.0;
      const double last_x = target.type == TargetType::kCirclesAsymmetric
                                ? (2.0 * (target.cols - 1) + (target.rows > 1 ? 1.0 : 0.0)) * s
                                : (target.cols - 1) * s;
      r = {-extent, -extent, last_x + extent, (target.rows - 1) * s + extent};
      break;
    }
    case TargetType::kCharuco:  // origin at the squares' outer corner (target.hpp)
      r = {-margin, -margin, (target.cols + 1) * s + margin, (target.rows + 1) * s + margin};
      break;
    default:
      r = {-s - margin, -s - margin, target.cols * s + margin, target.rows * s + margin};
      break;
  }
  return r;
}

cv::Mat renderTarget(const PixelRayGrid& rays, const TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng) {
  validateTarget(target);
  validateOptions(options);
  const std::uint64_t noise_seed = rng();
  cv::Mat image;
  if (internal::isTextured(target)) {
    image = internal::renderTextureLevels(rays, target, camera_T_target, options);
  } else {
    const FrameRenderer renderer(rays, target, camera_T_target, options);
    image.create(rays.camera().height, rays.camera().width, CV_32F);
    cv::parallel_for_(cv::Range(0, image.rows),
                      [&](const cv::Range& range) { renderer.renderRows(range, &image); });
  }
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px, options.blur_sigma_px,
                     cv::BORDER_REPLICATE);
  }
  if (options.noise_sigma > 0) addNoise(options.noise_sigma, noise_seed, &image);
  cv::Mat out;
  image.convertTo(out, CV_8U);  // rounds to nearest and saturates to [0, 255]
  return out;
}

cv::Mat renderTarget(const CameraIntrinsics& camera, const TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng) {
  validateTarget(target);
  validateOptions(options);
  const PixelRayGrid rays(camera);
  return renderTarget(rays, target, camera_T_target, options, rng);
}

}  // namespace pickcell::sim
