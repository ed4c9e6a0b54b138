// The layout check: is a labelling of grid points an image of the target's layout?
//
// A single homography over the whole board cannot tell: lens distortion bends the imaged rows and
// columns (k1 -0.13 on a full-HD board leaves 6-11 px of residual), while a wrong labelling can
// be off by less. Over a 3 x 3 neighbourhood of grid points, though, the lens is close to a
// projective map (the bending of a line over two spacings is a small fraction of a spacing even
// at |k1| 0.3), whereas a swapped point, a shifted row or a mis-ordered grid breaks the
// collinearity of the points of that neighbourhood by a good part of a spacing. So every 3 x 3
// window of the labelling (2 x n on a grid of two rows) is fitted with its own homography and
// its worst residual is measured in units of the window's own spacing.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Dense>

#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

using Eigen::Vector2d;

// Hartley normalisation: centroid to the origin, mean distance sqrt(2).
Eigen::Matrix3d normalisation(const std::vector<Vector2d>& points) {
  Vector2d mean = Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  double spread = 0;
  for (const auto& p : points) spread += (p - mean).norm();
  spread /= static_cast<double>(points.size());
  const double s = spread > 0 ? std::sqrt(2.0) / spread : 1.0;
  Eigen::Matrix3d t;
  t << s, 0, -s * mean.x(), 0, s, -s * mean.y(), 0, 0, 1;
  return t;
}

// The smallest distance between index neighbours of a window (pixels).
double windowSpacing(const std::vector<Vector2d>& image, int r0, int c0, int wr, int wc, int cols) {
  double spacing = std::numeric_limits<double>::infinity();
  const auto at = [&](int i, int j) { return image[static_cast<std::size_t>(i * cols + j)]; };
  for (int i = r0; i < r0 + wr; ++i) {
    for (int j = c0; j < c0 + wc; ++j) {
      if (j + 1 < c0 + wc) spacing = std::min(spacing, (at(i, j + 1) - at(i, j)).norm());
      if (i + 1 < r0 + wr) spacing = std::min(spacing, (at(i + 1, j) - at(i, j)).norm());
    }
  }
  return spacing;
}

}  // namespace

bool fitHomography(const std::vector<Vector2d>& src, const std::vector<Vector2d>& dst,
                   Eigen::Matrix3d* h) {
  if (src.size() != dst.size() || src.size() < 4) return false;
  const Eigen::Matrix3d ts = normalisation(src);
  const Eigen::Matrix3d td = normalisation(dst);
  Eigen::Matrix<double, 9, 9> ata = Eigen::Matrix<double, 9, 9>::Zero();
  for (std::size_t k = 0; k < src.size(); ++k) {
    const Eigen::Vector3d s = ts * src[k].homogeneous();
    const Eigen::Vector3d d = td * dst[k].homogeneous();
    Eigen::Matrix<double, 9, 1> r1;
    Eigen::Matrix<double, 9, 1> r2;
    r1 << s.x(), s.y(), 1, 0, 0, 0, -d.x() * s.x(), -d.x() * s.y(), -d.x();
    r2 << 0, 0, 0, s.x(), s.y(), 1, -d.y() * s.x(), -d.y() * s.y(), -d.y();
    ata += r1 * r1.transpose() + r2 * r2.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(ata);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, 9, 1> v = eig.eigenvectors().col(0);
  Eigen::Matrix3d hn;
  hn << v(0), v(1), v(2), v(3), v(4), v(5), v(6), v(7), v(8);
  *h = td.inverse() * hn * ts;
  if (!h->allFinite() || std::abs(h->determinant()) < 1e-300) return false;
  *h /= (*h)(2, 2) != 0 ? (*h)(2, 2) : h->norm();
  return h->allFinite();
}

LayoutFit localLayoutFit(const std::vector<Vector2d>& image,
                         const std::vector<Eigen::Vector3d>& object, int rows, int cols) {
  LayoutFit fit;
  if (rows < 2 || cols < 2 || image.size() != static_cast<std::size_t>(rows * cols) ||
      object.size() != image.size()) {
    fit.worst_ratio = fit.worst_px = std::numeric_limits<double>::infinity();
    return fit;
  }
  const int wr = std::min(rows, 3);
  const int wc = std::min(cols, 3);
  std::vector<Vector2d> src;
  std::vector<Vector2d> dst;
  for (int r0 = 0; r0 + wr <= rows; ++r0) {
    for (int c0 = 0; c0 + wc <= cols; ++c0) {
      src.clear();
      dst.clear();
      for (int i = r0; i < r0 + wr; ++i) {
        for (int j = c0; j < c0 + wc; ++j) {
          const auto k = static_cast<std::size_t>(i * cols + j);
          src.push_back(object[k].head<2>());
          dst.push_back(image[k]);
        }
      }
      Eigen::Matrix3d h;
      double worst_px = std::numeric_limits<double>::infinity();
      if (fitHomography(src, dst, &h)) {
        worst_px = 0;
        for (std::size_t k = 0; k < src.size(); ++k) {
          const Vector2d p = (h * src[k].homogeneous()).hnormalized();
          const double e = (p - dst[k]).norm();
          worst_px =
              std::isfinite(e) ? std::max(worst_px, e) : std::numeric_limits<double>::infinity();
        }
      }
      const double spacing = windowSpacing(image, r0, c0, wr, wc, cols);
      const double ratio =
          spacing > 0 ? worst_px / spacing : std::numeric_limits<double>::infinity();
      if (!(ratio <= fit.worst_ratio)) {
        fit.worst_ratio = ratio;
        fit.worst_px = worst_px;
        fit.row = r0;
        fit.col = c0;
      }
    }
  }
  return fit;
}

Eigen::Matrix3d cornerHomography(const std::vector<Vector2d>& image,
                                 const std::vector<Eigen::Vector3d>& object, int rows, int cols,
                                 const Eigen::Matrix3d& fallback) {
  const int wr = std::min(rows, 3);
  const int wc = std::min(cols, 3);
  std::vector<Vector2d> src;
  std::vector<Vector2d> dst;
  for (int i = 0; i < wr; ++i) {
    for (int j = 0; j < wc; ++j) {
      const auto k = static_cast<std::size_t>(i * cols + j);
      if (k >= image.size() || k >= object.size()) return fallback;
      src.push_back(object[k].head<2>());
      dst.push_back(image[k]);
    }
  }
  Eigen::Matrix3d h;
  return fitHomography(src, dst, &h) ? h : fallback;
}

}  // namespace pickcell::vision::internal
