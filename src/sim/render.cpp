#include "sim/render.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <ceres/jet.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace pickcell::sim {

using vision::CameraIntrinsics;
using vision::TargetSpec;
using vision::TargetType;
using vision::distortNormalised;
namespace {

using Jet2 = ceres::Jet<double, 2>;

// Newton on the forward model of camera_model.hpp (its derivatives by autodiff), so the inverse
// can never drift from the projection. `xy` is the start on entry and the solution on exit.
bool invertDistortion(const std::array<Jet2, 9>& params, double xd_target, double yd_target,
                      Eigen::Vector2d* xy) {
  double x = xy->x();
  double y = xy->y();
  for (int iteration = 0; iteration < 30; ++iteration) {
    Jet2 jx(x, 0);
    Jet2 jy(y, 1);
    Jet2 xd;
    Jet2 yd;
    distortNormalised(params.data(), jx, jy, &xd, &yd);
    const double rx = xd.a - xd_target;
    const double ry = yd.a - yd_target;
    const double a = xd.v[0], b = xd.v[1], c = yd.v[0], d = yd.v[1];
    const double det = a * d - b * c;
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return false;
    const double dx = (d * rx - b * ry) / det;
    const double dy = (a * ry - c * rx) / det;
    x -= dx;
    y -= dy;
    if (!std::isfinite(x) || !std::isfinite(y)) return false;
    // Quadratic convergence: once the step is this small the remaining error is far below it.
    if (std::abs(dx) + std::abs(dy) < 1e-11) {
      *xy = {x, y};
      return true;
    }
  }
  return false;
}

std::array<Jet2, 9> jetParameters(const CameraIntrinsics& camera) {
  const auto p = camera.parameters();
  std::array<Jet2, 9> jets;
  for (std::size_t i = 0; i < 9; ++i) jets[i] = Jet2(p[i]);
  return jets;
}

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
        "renderTarget: target type 'apriltag' is not supported; expected circles_asymmetric, "
        "circles_symmetric or chessboard");
  }
  if (target.rows < 1 || target.cols < 1) {
    throw std::invalid_argument("renderTarget: " + name + " needs rows >= 1 and cols >= 1, got " +
                                std::to_string(target.rows) + " x " + std::to_string(target.cols));
  }
  if (!(target.spacing_mm > 0) || !std::isfinite(target.spacing_mm)) {
    throw std::invalid_argument("renderTarget: spacing_mm must be > 0, got " +
                                std::to_string(target.spacing_mm));
  }
  if (target.type != TargetType::kChessboard &&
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
    default:
      r = {-s - margin, -s - margin, target.cols * s + margin, target.rows * s + margin};
      break;
  }
  return r;
}

PixelRayGrid::PixelRayGrid(const CameraIntrinsics& camera) : camera_(camera) {
  if (camera.width < 1 || camera.height < 1 || !(camera.fx > 0) || !(camera.fy > 0)) {
    throw std::invalid_argument("PixelRayGrid: camera needs width, height, fx, fy > 0, got " +
                                std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                                ", fx " + std::to_string(camera.fx) + ", fy " +
                                std::to_string(camera.fy));
  }
  const int cols = camera.width + 1;
  const int rows = camera.height + 1;
  corners_.assign(2 * static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows), 0.0f);
  const auto params = jetParameters(camera);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& range) {
    for (int v = range.start; v < range.end; ++v) {
      const double yd = (v - 0.5 - camera_.cy) / camera_.fy;
      bool have_previous = false;
      Eigen::Vector2d previous(0, 0);
      for (int u = 0; u < cols; ++u) {
        const double xd = (u - 0.5 - camera_.cx) / camera_.fx;
        // Along a row the solution moves smoothly: start from the neighbour's.
        Eigen::Vector2d xy = have_previous ? previous : Eigen::Vector2d(xd, yd);
        have_previous = invertDistortion(params, xd, yd, &xy);
        const std::size_t i = 2 * (static_cast<std::size_t>(v) * static_cast<std::size_t>(cols) +
                                   static_cast<std::size_t>(u));
        corners_[i] = have_previous ? static_cast<float>(xy.x()) : nan;
        corners_[i + 1] = have_previous ? static_cast<float>(xy.y()) : nan;
        if (have_previous) previous = xy;
      }
    }
  });
}

bool PixelRayGrid::ray(double u, double v, Eigen::Vector2d* xy) const {
  const auto params = jetParameters(camera_);
  const double xd = (u - camera_.cx) / camera_.fx;
  const double yd = (v - camera_.cy) / camera_.fy;
  // Start from the grid's bilinear interpolation when inside it, else from the pinhole guess.
  const double gu = u + 0.5;
  const double gv = v + 0.5;
  Eigen::Vector2d start(xd, yd);
  if (gu >= 0 && gv >= 0 && gu <= camera_.width && gv <= camera_.height) {
    const int u0 = std::min(static_cast<int>(gu), camera_.width - 1);
    const int v0 = std::min(static_cast<int>(gv), camera_.height - 1);
    const double a = gu - u0;
    const double b = gv - v0;
    const Eigen::Vector2d c00 = corner(u0, v0).cast<double>();
    const Eigen::Vector2d c10 = corner(u0 + 1, v0).cast<double>();
    const Eigen::Vector2d c01 = corner(u0, v0 + 1).cast<double>();
    const Eigen::Vector2d c11 = corner(u0 + 1, v0 + 1).cast<double>();
    const Eigen::Vector2d interpolated =
        (1 - b) * ((1 - a) * c00 + a * c10) + b * ((1 - a) * c01 + a * c11);
    if (interpolated.allFinite()) start = interpolated;
  }
  *xy = start;
  return invertDistortion(params, xd, yd, xy);
}

cv::Mat renderTarget(const PixelRayGrid& rays, const TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng) {
  validateTarget(target);
  validateOptions(options);
  const std::uint64_t noise_seed = rng();
  const CameraIntrinsics& camera = rays.camera();
  const int width = camera.width;
  const int height = camera.height;
  const BoardModel board(target, options);
  const auto params = jetParameters(camera);

  float levels[3] = {static_cast<float>(options.background), static_cast<float>(options.board),
                     static_cast<float>(options.feature)};
  if (options.light_on_dark) std::swap(levels[kBoard], levels[kFeature]);

  // Rays are cast from the camera centre in target coordinates.
  const geometry::Transform target_T_camera = camera_T_target.inverse();
  const Eigen::Matrix3d rotation = target_T_camera.linear();
  const Eigen::Vector3d origin = target_T_camera.translation();
  auto toBoard = [&](double x, double y, double* bx, double* by) {
    const Eigen::Vector3d d = rotation.col(0) * x + rotation.col(1) * y + rotation.col(2);
    if (!(d.z() * origin.z() < 0)) return false;  // parallel to or pointing away from the plane
    const double s = -origin.z() / d.z();
    *bx = origin.x() + s * d.x();
    *by = origin.y() + s * d.y();
    return true;
  };

  // Edge pixels are cut into n x n cells. A cell whose corners all see the same boundary
  // primitive is cut analytically along it; one at a junction (chessboard corner, board corner)
  // is point-sampled with an N-rooks pattern (one sample per sub-row and sub-column).
  const int n = options.supersampling;
  constexpr int kJunctionSamples = 4;
  std::array<double, kJunctionSamples * kJunctionSamples> rook_x{};
  std::array<double, kJunctionSamples * kJunctionSamples> rook_y{};
  for (int i = 0; i < kJunctionSamples; ++i) {
    for (int j = 0; j < kJunctionSamples; ++j) {
      const auto k = static_cast<std::size_t>(i * kJunctionSamples + j);
      constexpr double kCount = kJunctionSamples * kJunctionSamples;
      rook_x[k] = (i * kJunctionSamples + j + 0.5) / kCount;
      rook_y[k] = (j * kJunctionSamples + i + 0.5) / kCount;
    }
  }

  cv::Mat image(height, width, CV_32F);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& range) {
    // Board-plane points of two consecutive rows of pixel corners.
    std::vector<double> upper(2 * static_cast<std::size_t>(width + 1));
    std::vector<double> lower(upper.size());
    auto cornerRow = [&](int v, std::vector<double>& out) {
      for (int u = 0; u <= width; ++u) {
        const Eigen::Vector2f c = rays.corner(u, v);
        double bx = nan;
        double by = nan;
        if (!c.allFinite() || !toBoard(c.x(), c.y(), &bx, &by)) bx = by = nan;
        out[2 * static_cast<std::size_t>(u)] = bx;
        out[2 * static_cast<std::size_t>(u) + 1] = by;
      }
    };
    const auto lattice_size = static_cast<std::size_t>((n + 1) * (n + 1));
    std::vector<Hit> lattice(lattice_size);
    cornerRow(range.start, upper);
    for (int v = range.start; v < range.end; ++v) {
      cornerRow(v + 1, lower);
      auto* row = image.ptr<float>(v);
      for (int u = 0; u < width; ++u) {
        const auto i0 = 2 * static_cast<std::size_t>(u);
        const auto i1 = i0 + 2;
        const double px[4] = {upper[i0], upper[i1], lower[i0], lower[i1]};
        const double py[4] = {upper[i0 + 1], upper[i1 + 1], lower[i0 + 1], lower[i1 + 1]};
        int valid = 0;
        for (int k = 0; k < 4; ++k) valid += std::isfinite(px[k]) ? 1 : 0;
        // No corner ray meets the plane: the horizon is not in this pixel, all background.
        if (valid == 0) {
          row[u] = levels[kBackground];
          continue;
        }
        if (valid == 4) {
          const double mx = 0.25 * (px[0] + px[1] + px[2] + px[3]);
          const double my = 0.25 * (py[0] + py[1] + py[2] + py[3]);
          double radius2 = 0;
          for (int k = 0; k < 4; ++k) {
            radius2 = std::max(radius2, (px[k] - mx) * (px[k] - mx) + (py[k] - my) * (py[k] - my));
          }
          const double radius = std::sqrt(radius2);
          const Hit hit = board.classify(mx, my);
          // 2 % slack covers the slight bending of pixel edges by the distortion and the grid's
          // float rounding; any doubt only costs the finer path.
          if (hit.clearance > radius * 1.02 + 1e-9) {
            row[u] = levels[hit.region];
            continue;
          }
        }
        // Edge pixel: exact rays, each started from the corner grid's bilinear interpolation.
        const Eigen::Vector2d c00 = rays.corner(u, v).cast<double>();
        const Eigen::Vector2d c10 = rays.corner(u + 1, v).cast<double>();
        const Eigen::Vector2d c01 = rays.corner(u, v + 1).cast<double>();
        const Eigen::Vector2d c11 = rays.corner(u + 1, v + 1).cast<double>();
        auto sample = [&](double a, double b) {  // a, b in [0, 1] across the pixel
          const double xd = (u - 0.5 + a - camera.cx) / camera.fx;
          const double yd = (v - 0.5 + b - camera.cy) / camera.fy;
          Eigen::Vector2d xy = (1 - b) * ((1 - a) * c00 + a * c10) + b * ((1 - a) * c01 + a * c11);
          if (!xy.allFinite()) xy = {xd, yd};
          double bx = 0;
          double by = 0;
          if (invertDistortion(params, xd, yd, &xy) && toBoard(xy.x(), xy.y(), &bx, &by)) {
            return board.classify(bx, by);
          }
          return Hit{kBackground, 0.0, -1};
        };
        for (int b = 0; b <= n; ++b) {
          for (int a = 0; a <= n; ++a) {
            lattice[static_cast<std::size_t>(b * (n + 1) + a)] =
                sample(static_cast<double>(a) / n, static_cast<double>(b) / n);
          }
        }
        double sum = 0;
        for (int b = 0; b < n; ++b) {
          for (int a = 0; a < n; ++a) {
            const Hit& h00 = lattice[static_cast<std::size_t>(b * (n + 1) + a)];
            const Hit& h10 = lattice[static_cast<std::size_t>(b * (n + 1) + a + 1)];
            const Hit& h01 = lattice[static_cast<std::size_t>((b + 1) * (n + 1) + a)];
            const Hit& h11 = lattice[static_cast<std::size_t>((b + 1) * (n + 1) + a + 1)];
            const int r0 = h00.region;
            if (h10.region == r0 && h01.region == r0 && h11.region == r0) {
              sum += levels[r0];
              continue;
            }
            int r1 = -1;
            bool two_regions = true;
            for (const Hit* h : {&h10, &h01, &h11}) {
              if (h->region == r0) continue;
              if (r1 < 0) r1 = h->region;
              two_regions = two_regions && h->region == r1;
            }
            const int primitive = h00.primitive;
            if (two_regions && primitive >= 0 && h10.primitive == primitive &&
                h01.primitive == primitive && h11.primitive == primitive) {
              // Signed distance to the one boundary, positive on r0's side.
              auto signedDistance = [r0](const Hit& h) {
                return h.region == r0 ? h.clearance : -h.clearance;
              };
              const double f = positiveFraction(signedDistance(h00), signedDistance(h10),
                                                signedDistance(h11), signedDistance(h01));
              sum += f * levels[r0] + (1 - f) * levels[r1];
              continue;
            }
            double cell = 0;
            for (std::size_t k = 0; k < rook_x.size(); ++k) {
              cell += levels[sample((a + rook_x[k]) / n, (b + rook_y[k]) / n).region];
            }
            sum += cell / static_cast<double>(rook_x.size());
          }
        }
        row[u] = static_cast<float>(sum / (n * n));
      }
      std::swap(upper, lower);
    }
  });

  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px, options.blur_sigma_px,
                     cv::BORDER_REPLICATE);
  }
  if (options.noise_sigma > 0) {
    // One generator per row, seeded from a single draw: the same image for any thread count.
    const auto sigma = static_cast<float>(options.noise_sigma);
    cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& range) {
      for (int v = range.start; v < range.end; ++v) {
        std::mt19937_64 row_rng(mix64(noise_seed ^ mix64(static_cast<std::uint64_t>(v))));
        auto* row = image.ptr<float>(v);
        // Marsaglia's polar method, two normals from one 64-bit draw: 24-bit uniforms are ample
        // for noise that is rounded to grey levels, and it halves the frame's noise cost.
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
