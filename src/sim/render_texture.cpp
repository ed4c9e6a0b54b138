#include "sim/render_texture.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>

#include "sim/render_internal.hpp"

namespace pickcell::sim::internal {

using vision::TargetSpec;
using vision::TargetType;
namespace {

// Texels per square: fine enough that a texel images smaller than a pixel at usual distances
// (15 mm squares: 0.075 mm), bounded so that a large board stays a few megabytes.
constexpr int kMaxTexelsPerSquare = 200;
constexpr double kMaxTexels = 16e6;

int texelsPerSquare(const TargetSpec& target) {
  const double squares = static_cast<double>(target.cols + 1) * (target.rows + 1);
  return std::clamp(static_cast<int>(std::sqrt(kMaxTexels / squares)), 8, kMaxTexelsPerSquare);
}

// Grey levels of the board: texture value t in [0, 255] maps linearly from `dark` to `light`.
struct Levels {
  float background = 0;
  float dark = 0;
  float light = 0;
};

// Bilinear lookup of the board texture at target-frame points (mm); the paper margin beyond the
// squares is white, the world beyond the board rectangle is background.
class TextureSampler {
 public:
  TextureSampler(const BoardTexture& texture, const BoardRectangle& rect, const Levels& levels)
      : texture_(texture), rect_(rect), levels_(levels) {}

  float level(double x, double y) const {
    if (!(x >= rect_.x_min && x <= rect_.x_max && y >= rect_.y_min && y <= rect_.y_max)) {
      return levels_.background;
    }
    // Texel centres at (i + 0.5) * texel_mm: a square edge, between two texels, is at the exact
    // half-way level.
    const double tx = x / texture_.texel_mm - 0.5;
    const double ty = y / texture_.texel_mm - 0.5;
    const double fx = std::floor(tx);
    const double fy = std::floor(ty);
    const int i = static_cast<int>(fx);
    const int j = static_cast<int>(fy);
    const double ax = tx - fx;
    const double ay = ty - fy;
    const double t = (1 - ay) * ((1 - ax) * texel(i, j) + ax * texel(i + 1, j)) +
                     ay * ((1 - ax) * texel(i, j + 1) + ax * texel(i + 1, j + 1));
    return levels_.dark + (levels_.light - levels_.dark) * static_cast<float>(t / 255.0);
  }

  // True when every point is beyond the same side of the board rectangle: all background.
  bool allOutside(const std::array<double, 8>& xy) const {
    bool left = true, right = true, top = true, bottom = true;
    for (std::size_t k = 0; k < 8; k += 2) {
      left = left && xy[k] < rect_.x_min;
      right = right && xy[k] > rect_.x_max;
      top = top && xy[k + 1] < rect_.y_min;
      bottom = bottom && xy[k + 1] > rect_.y_max;
    }
    return left || right || top || bottom;
  }

 private:
  double texel(int i, int j) const {
    if (i < 0 || j < 0 || i >= texture_.image.cols || j >= texture_.image.rows) return 255.0;
    return texture_.image.at<unsigned char>(j, i);
  }

  const BoardTexture& texture_;
  const BoardRectangle rect_;
  const Levels levels_;
};

// n x n samples per pixel in an N-rooks pattern (one per sub-row and sub-column of n * n), so a
// near-axis-aligned edge is resolved to 1 / n^2 of a pixel, not 1 / n.
std::vector<Eigen::Vector2d> rookOffsets(int n) {
  std::vector<Eigen::Vector2d> offsets;
  const double count = static_cast<double>(n) * n;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      offsets.emplace_back((i * n + j + 0.5) / count, (j * n + i + 0.5) / count);
    }
  }
  return offsets;
}

class TextureRenderer {
 public:
  TextureRenderer(const PixelRayGrid& rays, const TextureSampler& sampler,
                  const geometry::Transform& camera_T_target, float background, int n)
      : rays_(rays),
        sampler_(sampler),
        plane_(camera_T_target),
        background_(background),
        offsets_(rookOffsets(n)) {}

  void renderRows(const cv::Range& range, cv::Mat* image) const {
    for (int v = range.start; v < range.end; ++v) {
      auto* row = image->ptr<float>(v);
      for (int u = 0; u < rays_.camera().width; ++u) row[u] = pixel(u, v);
    }
  }

 private:
  float pixel(int u, int v) const {
    const std::array<Eigen::Vector2d, 4> c = {
        rays_.corner(u, v).cast<double>(), rays_.corner(u + 1, v).cast<double>(),
        rays_.corner(u, v + 1).cast<double>(), rays_.corner(u + 1, v + 1).cast<double>()};
    std::array<double, 8> board{};
    for (std::size_t k = 0; k < 4; ++k) {
      // A corner whose ray the lens model cannot invert, or that misses the plane: the board is
      // not in this pixel as far as the model can tell.
      if (!c[k].allFinite() ||
          !plane_.intersect(c[k].x(), c[k].y(), &board[2 * k], &board[2 * k + 1])) {
        return background_;
      }
    }
    if (sampler_.allOutside(board)) return background_;
    double sum = 0;
    for (const Eigen::Vector2d& o : offsets_) {
      // The pixel's rays, bilinear between its corners' (the lens bends far less within a pixel).
      const Eigen::Vector2d xy = (1 - o.y()) * ((1 - o.x()) * c[0] + o.x() * c[1]) +
                                 o.y() * ((1 - o.x()) * c[2] + o.x() * c[3]);
      double bx = 0;
      double by = 0;
      sum += plane_.intersect(xy.x(), xy.y(), &bx, &by) ? sampler_.level(bx, by) : background_;
    }
    return static_cast<float>(sum / static_cast<double>(offsets_.size()));
  }

  const PixelRayGrid& rays_;
  const TextureSampler& sampler_;
  const BoardPlane plane_;
  const float background_;
  const std::vector<Eigen::Vector2d> offsets_;
};

}  // namespace

bool isTextured(const TargetSpec& target) {
  return target.type == TargetType::kCharuco;
}

void validateTexturedTarget(const TargetSpec& target) {
  if (target.rows < 2 || target.cols < 2) {
    throw std::invalid_argument("renderTarget: charuco needs at least 3 x 3 squares, got " +
                                std::to_string(target.cols + 1) + " x " +
                                std::to_string(target.rows + 1));
  }
  if (!(target.marker_mm > 0) || !(target.marker_mm < target.spacing_mm) ||
      !std::isfinite(target.spacing_mm)) {
    throw std::invalid_argument("renderTarget: charuco needs 0 < marker_mm < square size, got " +
                                std::to_string(target.marker_mm) + " and " +
                                std::to_string(target.spacing_mm));
  }
  const std::optional<vision::ArucoDictionary> dict = vision::arucoDictionary(target.dictionary);
  if (!dict || dict->markers < vision::charucoMarkerCount(target)) {
    throw std::invalid_argument("renderTarget: charuco dictionary '" + target.dictionary +
                                "' is unknown or too small for the board; expected one of " +
                                vision::arucoDictionaryNames());
  }
}

BoardTexture drawBoardTexture(const TargetSpec& target) {
  validateTexturedTarget(target);
  const int per_square = texelsPerSquare(target);
  const auto dict = vision::arucoDictionary(target.dictionary);
  const cv::Ptr<cv::aruco::CharucoBoard> board = cv::aruco::CharucoBoard::create(
      target.cols + 1, target.rows + 1, static_cast<float>(target.spacing_mm),
      static_cast<float>(target.marker_mm), cv::aruco::getPredefinedDictionary(dict->opencv_id));
  BoardTexture texture;
  // The exact aspect ratio and no margin: the squares fill the image, edges on texel boundaries.
  board->draw(cv::Size((target.cols + 1) * per_square, (target.rows + 1) * per_square),
              texture.image, 0, 1);
  texture.texel_mm = target.spacing_mm / per_square;
  return texture;
}

cv::Mat renderTextureLevels(const PixelRayGrid& rays, const TargetSpec& target,
                            const geometry::Transform& camera_T_target,
                            const RenderOptions& options) {
  const BoardTexture texture = drawBoardTexture(target);
  Levels levels{static_cast<float>(options.background), static_cast<float>(options.feature),
                static_cast<float>(options.board)};
  if (options.light_on_dark) std::swap(levels.dark, levels.light);
  const TextureSampler sampler(texture, boardRectangle(target, options), levels);
  const TextureRenderer renderer(rays, sampler, camera_T_target, levels.background,
                                 options.supersampling);
  cv::Mat image(rays.camera().height, rays.camera().width, CV_32F);
  cv::parallel_for_(cv::Range(0, image.rows),
                    [&](const cv::Range& range) { renderer.renderRows(range, &image); });
  return image;
}

}  // namespace pickcell::sim::internal
