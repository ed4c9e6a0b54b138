// Sub-pixel circle centres. A blob detector's centre comes from thresholded contours and is off by
// a tenth of a pixel or more; here each blob is measured on the grey levels themselves.
//
// Both methods measure the centre of the imaged disk (the centroid of the ellipse-like image of
// the circle), which is what a symmetric blur preserves. Under perspective that point is not the
// projection of the circle's centre; the difference is small and deterministic (see the report in
// tests/vision/test_detector.cpp), so a solver can model it.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "geometry/transform.hpp"
#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

using Eigen::Vector2d;

// The blob's extent from a local Otsu segmentation: centre, principal axes and semi-axes.
struct BlobShape {
  Vector2d centre;
  Eigen::Matrix2d axes;  // columns: unit major, unit minor axis
  double a = 0;          // semi-axes, pixels
  double b = 0;
};

// A patch of the image around a blob, in image coordinates (pixel centres at integers).
struct Patch {
  cv::Rect rect;
  cv::Mat pixels;  // CV_8U view
};

Patch makePatch(const cv::Mat& gray, const Vector2d& c, double half) {
  const int x0 = std::max(0, static_cast<int>(std::floor(c.x() - half)));
  const int y0 = std::max(0, static_cast<int>(std::floor(c.y() - half)));
  const int x1 = std::min(gray.cols, static_cast<int>(std::ceil(c.x() + half)) + 1);
  const int y1 = std::min(gray.rows, static_cast<int>(std::ceil(c.y() + half)) + 1);
  Patch p;
  if (x1 - x0 < 5 || y1 - y0 < 5) return p;
  p.rect = cv::Rect(x0, y0, x1 - x0, y1 - y0);
  p.pixels = gray(p.rect);
  return p;
}

// The elliptical window grown by `t` pixels: q1^2 / (a + t)^2 + q2^2 / (b + t)^2 <= 1.
// `q` is p - c in the blob's axes.
double windowValueAt(const BlobShape& s, const Vector2d& q, double t) {
  const double ea = s.a + t;
  const double eb = s.b + t;
  return (q.x() * q.x()) / (ea * ea) + (q.y() * q.y()) / (eb * eb);
}

double windowValue(const BlobShape& s, const Vector2d& c, double t, const Vector2d& p) {
  return windowValueAt(s, s.axes.transpose() * (p - c), t);
}

// The patch pixels (patch coordinates, end exclusive) that can lie in the window W(t) about `c`:
// its bounding box with a pixel to spare. Loops over the window skip the rest of the patch.
cv::Rect windowBox(const Patch& patch, const BlobShape& s, const Vector2d& c, double t) {
  const double ea = s.a + t;
  const double eb = s.b + t;
  const double hx = std::hypot(ea * s.axes(0, 0), eb * s.axes(0, 1)) + 1.0;
  const double hy = std::hypot(ea * s.axes(1, 0), eb * s.axes(1, 1)) + 1.0;
  const int x0 = std::max(0, static_cast<int>(std::floor(c.x() - hx)) - patch.rect.x);
  const int y0 = std::max(0, static_cast<int>(std::floor(c.y() - hy)) - patch.rect.y);
  const int x1 =
      std::min(patch.pixels.cols, static_cast<int>(std::ceil(c.x() + hx)) + 1 - patch.rect.x);
  const int y1 =
      std::min(patch.pixels.rows, static_cast<int>(std::ceil(c.y() + hy)) + 1 - patch.rect.y);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

// Segments the blob at `c`; false when no blob of the expected polarity is there.
bool measureShape(const Patch& patch, const Vector2d& c, bool dark, BlobShape* shape,
                  cv::Mat* other_blobs) {
  cv::Mat binary;
  cv::threshold(patch.pixels, binary, 0, 255,
                (dark ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY) | cv::THRESH_OTSU);
  const int cx = static_cast<int>(std::lround(c.x())) - patch.rect.x;
  const int cy = static_cast<int>(std::lround(c.y())) - patch.rect.y;
  if (cx < 0 || cy < 0 || cx >= binary.cols || cy >= binary.rows) return false;
  // The blob's own component: the one under the coarse centre, else the nearest one.
  cv::Point seed(cx, cy);
  if (binary.at<std::uint8_t>(cy, cx) == 0) {
    double best = std::numeric_limits<double>::infinity();
    for (int y = 0; y < binary.rows; ++y) {
      for (int x = 0; x < binary.cols; ++x) {
        const double d = std::hypot(x - cx, y - cy);
        if (binary.at<std::uint8_t>(y, x) != 0 && d < best) {
          best = d;
          seed = cv::Point(x, y);
        }
      }
    }
    if (best > 3.0) return false;
  }
  // A flood fill marks the component (8-connected, as the other blobs): on a patch it is several
  // times cheaper than labelling all components, which also wakes OpenCV's worker threads.
  constexpr std::uint8_t kOwn = 128;
  cv::floodFill(binary, seed, cv::Scalar(kOwn), nullptr, cv::Scalar(), cv::Scalar(), 8);
  double m0 = 0;
  Vector2d m1 = Vector2d::Zero();
  Eigen::Matrix2d m2 = Eigen::Matrix2d::Zero();
  *other_blobs = cv::Mat::zeros(binary.size(), CV_8U);
  for (int y = 0; y < binary.rows; ++y) {
    for (int x = 0; x < binary.cols; ++x) {
      const std::uint8_t l = binary.at<std::uint8_t>(y, x);
      if (l == kOwn) {
        const Vector2d p(x + patch.rect.x, y + patch.rect.y);
        m0 += 1;
        m1 += p;
        m2 += p * p.transpose();
      } else if (l != 0) {
        other_blobs->at<std::uint8_t>(y, x) = 255;
      }
    }
  }
  if (m0 < 4) return false;
  shape->centre = m1 / m0;
  const Eigen::Matrix2d cov = m2 / m0 - shape->centre * shape->centre.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  // A uniform ellipse of semi-axes a, b has second moments a^2 / 4 and b^2 / 4.
  shape->a = 2.0 * std::sqrt(std::max(eig.eigenvalues()(1), 0.25));
  shape->b = 2.0 * std::sqrt(std::max(eig.eigenvalues()(0), 0.25));
  shape->axes.col(0) = eig.eigenvectors().col(1);
  shape->axes.col(1) = eig.eigenvectors().col(0);
  return true;
}

// Background plane I = k0 + k1 x + k2 y fitted to the ring pixels, with one pass of outlier
// rejection (a neighbour's edge or a defect in the ring).
bool fitBackground(const std::vector<Vector2d>& ring_p, const std::vector<double>& ring_i,
                   Eigen::Vector3d* plane) {
  std::vector<bool> use(ring_p.size(), true);
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
    Eigen::Vector3d atb = Eigen::Vector3d::Zero();
    int count = 0;
    for (std::size_t k = 0; k < ring_p.size(); ++k) {
      if (!use[k]) continue;
      const Eigen::Vector3d row(1.0, ring_p[k].x(), ring_p[k].y());
      ata += row * row.transpose();
      atb += row * ring_i[k];
      ++count;
    }
    if (count < 8) return false;
    *plane = ata.ldlt().solve(atb);
    if (pass == 1) break;
    std::vector<double> residuals;
    for (std::size_t k = 0; k < ring_p.size(); ++k) {
      residuals.push_back(
          std::abs(ring_i[k] - plane->dot(Eigen::Vector3d(1.0, ring_p[k].x(), ring_p[k].y()))));
    }
    std::vector<double> sorted = residuals;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2),
                     sorted.end());
    const double limit = std::max(3.0 * 1.4826 * sorted[sorted.size() / 2], 1.5);
    for (std::size_t k = 0; k < ring_p.size(); ++k) use[k] = residuals[k] <= limit;
  }
  return true;
}

struct WindowStats {
  Vector2d centroid;
  Eigen::Vector3d background;
  double feature_level = 0;
  bool ok = false;
};

// Background-corrected grey-level centroid inside the elliptical window W(margin) about `c`.
// Unclamped linear weights keep the noise from biasing it.
WindowStats centroidInWindow(const Patch& patch, const BlobShape& shape, const Vector2d& c,
                             double margin, bool dark) {
  WindowStats out;
  std::vector<Vector2d> ring_p;
  std::vector<double> ring_i;
  std::vector<Vector2d> in_p;
  std::vector<double> in_i;
  double interior_sum = 0;
  int interior_n = 0;
  const double ring_inner = std::max(margin - 1.5, 0.5);
  const cv::Rect box = windowBox(patch, shape, c, margin);
  in_p.reserve(static_cast<std::size_t>(box.area()));
  in_i.reserve(static_cast<std::size_t>(box.area()));
  for (int y = box.y; y < box.y + box.height; ++y) {
    for (int x = box.x; x < box.x + box.width; ++x) {
      const Vector2d p(x + patch.rect.x, y + patch.rect.y);
      const Vector2d q = shape.axes.transpose() * (p - c);
      if (windowValueAt(shape, q, margin) > 1.0) continue;
      const double v = patch.pixels.at<std::uint8_t>(y, x);
      in_p.push_back(p);
      in_i.push_back(v);
      if (windowValueAt(shape, q, ring_inner) > 1.0) {
        ring_p.push_back(p);
        ring_i.push_back(v);
      }
      if (windowValueAt(shape, q, -0.5 * shape.b) <= 1.0) {
        interior_sum += v;
        ++interior_n;
      }
    }
  }
  if (!fitBackground(ring_p, ring_i, &out.background)) return out;
  double sw = 0;
  Vector2d swp = Vector2d::Zero();
  for (std::size_t k = 0; k < in_p.size(); ++k) {
    const double bg = out.background.dot(Eigen::Vector3d(1.0, in_p[k].x(), in_p[k].y()));
    const double w = dark ? bg - in_i[k] : in_i[k] - bg;
    sw += w;
    swp += w * in_p[k];
  }
  if (!(sw > 0)) return out;
  out.centroid = swp / sw;
  out.feature_level = interior_n > 0 ? interior_sum / interior_n : 0;
  out.ok = true;
  return out;
}

// The largest window margin (pixels beyond the blob's thresholded edge) that keeps the other
// blobs (with 2 px for their blur) and the patch border out.
double safeMargin(const Patch& patch, const BlobShape& shape, const cv::Mat& other_blobs) {
  cv::Mat near_others;
  cv::dilate(other_blobs, near_others, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  constexpr double kMaxMargin = 4.0;
  const cv::Rect box = windowBox(patch, shape, shape.centre, kMaxMargin + 1.0);
  for (double margin = kMaxMargin; margin >= 1.5; margin -= 0.5) {
    bool clear = true;
    for (int y = box.y; y < box.y + box.height && clear; ++y) {
      for (int x = box.x; x < box.x + box.width && clear; ++x) {
        const Vector2d p(x + patch.rect.x, y + patch.rect.y);
        const bool border =
            x == 0 || y == 0 || x == patch.pixels.cols - 1 || y == patch.pixels.rows - 1;
        if ((border || near_others.at<std::uint8_t>(y, x) != 0) &&
            windowValue(shape, shape.centre, margin + 1.0, p) <= 1.0) {
          clear = false;
        }
      }
    }
    if (clear) return margin;
  }
  return 0;
}

double bilinear(const cv::Mat& gray, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gray.cols || y0 + 1 >= gray.rows) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const double fx = x - x0;
  const double fy = y - y0;
  const auto at = [&](int xx, int yy) {
    return static_cast<double>(gray.at<std::uint8_t>(yy, xx));
  };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
         fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

// Ellipse through the mid-level crossings of rays from `c`; false if too few crossings.
bool ellipseFitCentre(const cv::Mat& gray, const BlobShape& shape, const WindowStats& stats,
                      const Vector2d& c, double margin, Vector2d* centre) {
  constexpr int kRays = 96;
  constexpr double kStep = 0.2;
  std::vector<cv::Point2f> edge;
  for (int r = 0; r < kRays; ++r) {
    const double phi = 2.0 * geometry::kPi * r / kRays;
    const Vector2d dir(std::cos(phi), std::sin(phi));
    const Vector2d q = shape.axes.transpose() * dir;
    // Ray length to the grown window's boundary.
    const double ea = shape.a + margin;
    const double eb = shape.b + margin;
    const double length = 1.0 / std::sqrt(q.x() * q.x() / (ea * ea) + q.y() * q.y() / (eb * eb));
    // Mid-level offset at sample i (t = i * kStep); NaN outside the image.
    const auto offset = [&](int i) {
      const Vector2d p = c + (i * kStep) * dir;
      const double v = bilinear(gray, p.x(), p.y());
      if (std::isnan(v)) return v;
      const double bg = stats.background.dot(Eigen::Vector3d(1.0, p.x(), p.y()));
      return v - 0.5 * (bg + stats.feature_level);  // changes sign at the edge
    };
    const int last = static_cast<int>(std::floor(length / kStep));
    double prev_d = offset(0);
    if (std::isnan(prev_d)) continue;
    // The first sign change along the ray: coarse steps first (a sign change between two
    // samples a coarse step apart), then the fine samples of that step only, which cuts the
    // samples to about a third. The steps are short enough against the blurred edge that a
    // double crossing inside one (noise) is not a concern.
    constexpr int kCoarse = 4;
    for (int i0 = 0; i0 < last;) {
      const int i1 = std::min(i0 + kCoarse, last);
      const double d1 = offset(i1);
      if (!std::isnan(d1) && (prev_d < 0) == (d1 < 0)) {
        i0 = i1;
        prev_d = d1;
        continue;
      }
      for (int i = i0 + 1; i <= i1; ++i) {
        const double d = i == i1 ? d1 : offset(i);
        if (std::isnan(d)) break;
        if ((prev_d < 0) != (d < 0)) {
          const double te = (i - 1 + prev_d / (prev_d - d)) * kStep;
          const Vector2d e = c + te * dir;
          edge.emplace_back(static_cast<float>(e.x()), static_cast<float>(e.y()));
          break;
        }
        prev_d = d;
      }
      break;  // an edge, or the image border
    }
  }
  if (edge.size() < kRays * 3 / 4) return false;
  const cv::RotatedRect fitted = cv::fitEllipseDirect(edge);
  *centre = Vector2d(fitted.center.x, fitted.center.y);
  return std::isfinite(centre->x()) && std::isfinite(centre->y()) &&
         (*centre - c).norm() < 0.5 * shape.b + 1.0;
}

}  // namespace

std::vector<Vector2d> refineCircleCentres(const cv::Mat& gray, const std::vector<Vector2d>& coarse,
                                          const std::vector<double>& diameters_px, bool dark,
                                          CentreRefinement method, int* unrefined) {
  std::vector<Vector2d> refined = coarse;
  if (unrefined != nullptr) *unrefined = 0;
  if (method == CentreRefinement::kNone) return refined;
  for (std::size_t k = 0; k < coarse.size(); ++k) {
    if (unrefined != nullptr) ++*unrefined;  // until it is refined below
    double nn = std::numeric_limits<double>::infinity();
    for (std::size_t m = 0; m < coarse.size(); ++m) {
      if (m != k) nn = std::min(nn, (coarse[m] - coarse[k]).norm());
    }
    const double d = k < diameters_px.size() && diameters_px[k] > 0 ? diameters_px[k] : 0.5 * nn;
    // Big enough for a tilted blob (major axis up to ~1.6x the blob size) and its blurred edge.
    const double half = std::min(std::max(1.0 * d + 6.0, 0.8 * nn), 2.0 * d + 10.0);
    const Patch patch = makePatch(gray, coarse[k], half);
    if (patch.pixels.empty()) continue;
    BlobShape shape;
    cv::Mat others;
    if (!measureShape(patch, coarse[k], dark, &shape, &others)) continue;
    const double margin = safeMargin(patch, shape, others);
    if (margin < 1.5) continue;  // no clean window: keep the coarse centre
    Vector2d c = shape.centre;
    WindowStats stats;
    bool ok = true;
    // Re-centre the window on the estimate: a window off-centre weighs the background residual
    // unevenly.
    for (int iteration = 0; iteration < 3; ++iteration) {
      stats = centroidInWindow(patch, shape, c, margin, dark);
      if (!stats.ok || (stats.centroid - shape.centre).norm() > 0.5 * shape.b + 1.0) {
        ok = false;
        break;
      }
      c = stats.centroid;
    }
    if (!ok) continue;
    if (method == CentreRefinement::kEllipseFit) {
      Vector2d e;
      if (ellipseFitCentre(gray, shape, stats, c, margin, &e)) c = e;
    }
    refined[k] = c;
    if (unrefined != nullptr) --*unrefined;
  }
  return refined;
}

}  // namespace pickcell::vision::internal
