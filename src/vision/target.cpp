#include "vision/target.hpp"

#include <array>
#include <utility>

namespace pickcell::vision {
namespace {

constexpr std::array<std::pair<TargetType, std::string_view>, 4> kTypeNames = {{
    {TargetType::kCirclesAsymmetric, "circles_asymmetric"},
    {TargetType::kCirclesSymmetric, "circles_symmetric"},
    {TargetType::kChessboard, "chessboard"},
    {TargetType::kAprilTag, "apriltag"},
}};

}  // namespace

std::string_view targetTypeName(TargetType type) {
  for (const auto& [t, name] : kTypeNames) {
    if (t == type) return name;
  }
  return "unknown";
}

std::optional<TargetType> parseTargetType(std::string_view name) {
  for (const auto& [t, n] : kTypeNames) {
    if (n == name) return t;
  }
  return std::nullopt;
}

int TargetSpec::pointCount() const {
  if (type == TargetType::kAprilTag) return 4 * static_cast<int>(tags.size());
  return rows * cols;
}

std::vector<Eigen::Vector3d> objectPoints(const TargetSpec& target) {
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(target.pointCount()));
  switch (target.type) {
    case TargetType::kCirclesAsymmetric:
      for (int i = 0; i < target.rows; ++i) {
        for (int j = 0; j < target.cols; ++j) {
          points.emplace_back((2 * j + i % 2) * target.spacing_mm, i * target.spacing_mm, 0.0);
        }
      }
      break;
    case TargetType::kCirclesSymmetric:
    case TargetType::kChessboard:
      for (int i = 0; i < target.rows; ++i) {
        for (int j = 0; j < target.cols; ++j) {
          points.emplace_back(j * target.spacing_mm, i * target.spacing_mm, 0.0);
        }
      }
      break;
    case TargetType::kAprilTag:
      for (const auto& tag : target.tags) {
        // vpDetectorAprilTag::getPolygon() order (AprilTag's own: counter-clockwise as seen,
        // starting bottom-left): bottom-left, bottom-right, top-right, top-left of the tag as
        // printed (official AprilTag images, upright). Tag frame: origin at the centre, x to the
        // printed tag's right, y down, z into the board; the frame of ViSP's getPose() with
        // setZAlignedWithCameraAxis(true). Checked against ViSP on the real eye-to-hand images
        // (tests/vision/test_detector.cpp). Beware: OpenCV 4's cv::aruco DICT_APRILTAG_* draws
        // the tags rotated by 180 degrees relative to the official images.
        const double h = tag.size_mm / 2.0;
        const std::array<Eigen::Vector3d, 4> corners = {
            Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0),
            Eigen::Vector3d(-h, -h, 0)};
        for (const auto& c : corners) points.push_back(tag.board_T_tag * c);
      }
      break;
  }
  return points;
}

}  // namespace pickcell::vision
