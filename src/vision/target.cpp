#include "vision/target.hpp"

#include <array>
#include <utility>

#include <opencv2/aruco/dictionary.hpp>

namespace pickcell::vision {
namespace {

constexpr std::array<std::pair<TargetType, std::string_view>, 5> kTypeNames = {{
    {TargetType::kCirclesAsymmetric, "circles_asymmetric"},
    {TargetType::kCirclesSymmetric, "circles_symmetric"},
    {TargetType::kChessboard, "chessboard"},
    {TargetType::kAprilTag, "apriltag"},
    {TargetType::kCharuco, "charuco"},
}};

// OpenCV 4.6's predefined dictionaries and their sizes (opencv2/aruco/dictionary.hpp).
using cv::aruco::PREDEFINED_DICTIONARY_NAME;
constexpr std::array<ArucoDictionary, 21> kDictionaries = {{
    {"DICT_4X4_50", PREDEFINED_DICTIONARY_NAME::DICT_4X4_50, 50},
    {"DICT_4X4_100", PREDEFINED_DICTIONARY_NAME::DICT_4X4_100, 100},
    {"DICT_4X4_250", PREDEFINED_DICTIONARY_NAME::DICT_4X4_250, 250},
    {"DICT_4X4_1000", PREDEFINED_DICTIONARY_NAME::DICT_4X4_1000, 1000},
    {"DICT_5X5_50", PREDEFINED_DICTIONARY_NAME::DICT_5X5_50, 50},
    {"DICT_5X5_100", PREDEFINED_DICTIONARY_NAME::DICT_5X5_100, 100},
    {"DICT_5X5_250", PREDEFINED_DICTIONARY_NAME::DICT_5X5_250, 250},
    {"DICT_5X5_1000", PREDEFINED_DICTIONARY_NAME::DICT_5X5_1000, 1000},
    {"DICT_6X6_50", PREDEFINED_DICTIONARY_NAME::DICT_6X6_50, 50},
    {"DICT_6X6_100", PREDEFINED_DICTIONARY_NAME::DICT_6X6_100, 100},
    {"DICT_6X6_250", PREDEFINED_DICTIONARY_NAME::DICT_6X6_250, 250},
    {"DICT_6X6_1000", PREDEFINED_DICTIONARY_NAME::DICT_6X6_1000, 1000},
    {"DICT_7X7_50", PREDEFINED_DICTIONARY_NAME::DICT_7X7_50, 50},
    {"DICT_7X7_100", PREDEFINED_DICTIONARY_NAME::DICT_7X7_100, 100},
    {"DICT_7X7_250", PREDEFINED_DICTIONARY_NAME::DICT_7X7_250, 250},
    {"DICT_7X7_1000", PREDEFINED_DICTIONARY_NAME::DICT_7X7_1000, 1000},
    {"DICT_ARUCO_ORIGINAL", PREDEFINED_DICTIONARY_NAME::DICT_ARUCO_ORIGINAL, 1024},
    {"DICT_APRILTAG_16h5", PREDEFINED_DICTIONARY_NAME::DICT_APRILTAG_16h5, 30},
    {"DICT_APRILTAG_25h9", PREDEFINED_DICTIONARY_NAME::DICT_APRILTAG_25h9, 35},
    {"DICT_APRILTAG_36h10", PREDEFINED_DICTIONARY_NAME::DICT_APRILTAG_36h10, 2320},
    {"DICT_APRILTAG_36h11", PREDEFINED_DICTIONARY_NAME::DICT_APRILTAG_36h11, 587},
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

std::optional<ArucoDictionary> arucoDictionary(std::string_view name) {
  for (const auto& d : kDictionaries) {
    if (d.name == name) return d;
  }
  return std::nullopt;
}

std::string arucoDictionaryNames() {
  std::string list;
  for (const auto& d : kDictionaries) list += (list.empty() ? "" : ", ") + std::string(d.name);
  return list;
}

int charucoMarkerCount(const TargetSpec& target) {
  return (target.cols + 1) * (target.rows + 1) / 2;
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
    case TargetType::kCharuco:
      // OpenCV 4.6's CharucoBoard::chessboardCorners, in mm (checked against OpenCV in
      // tests/vision/test_detector_charuco.cpp).
      for (int i = 0; i < target.rows; ++i) {
        for (int j = 0; j < target.cols; ++j) {
          points.emplace_back((j + 1) * target.spacing_mm, (i + 1) * target.spacing_mm, 0.0);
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
