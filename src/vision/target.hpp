// Calibration and work targets: what the board looks like and where its features are.
//
// Object points are in the target frame, in mm, z = 0 on the board surface. Circle grids and
// chessboards follow OpenCV's point order (row-major, patternSize = (cols, rows)), so a detection's
// i-th image point belongs to objectPoints()[i].
//
// ChArUco boards (OpenCV's cv::aruco::CharucoBoard, 4.6) map onto TargetSpec as: cols =
// squares_x - 1 and rows = squares_y - 1 (inner chessboard corners), spacing_mm = square side,
// marker_mm = marker side, dictionary = OpenCV's predefined dictionary name. Their target frame is
// OpenCV 4.6's board frame: origin at the outer corner of the squares where the first square
// (black, no marker) is, x along the squares_x squares, y along the squares_y squares (downwards on
// the board as cv::aruco::CharucoBoard::draw prints it), z into the board. Inner corner k (OpenCV's
// ChArUco corner id) is at ((k mod cols + 1) * spacing, (k div cols + 1) * spacing, 0).
// Markers carry ids 0, 1, ... in the white squares, row by row from the origin.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geometry/transform.hpp"

namespace YAML {
class Node;
}

namespace pickcell::vision {

enum class TargetType { kCirclesAsymmetric, kCirclesSymmetric, kChessboard, kAprilTag, kCharuco };

std::string_view targetTypeName(TargetType type);
std::optional<TargetType> parseTargetType(std::string_view name);

/// One AprilTag on a board; board_T_tag places its centre (tag frame: x right, y down in the
/// tag image, z into the board, as ViSP and OpenCV use).
struct AprilTagSpec {
  int id = 0;
  double size_mm = 0;  ///< side of the black square (the tag's outer black border)
  geometry::Transform board_T_tag = geometry::Transform::Identity();
};

struct TargetSpec {
  TargetType type = TargetType::kCirclesAsymmetric;
  int rows = 0;                    ///< circles or inner corners along the board's y axis
  int cols = 0;                    ///< circles or inner corners along the board's x axis
  double spacing_mm = 0;           ///< circle pitch, or square side (chessboard, charuco)
  double diameter_mm = 0;          ///< circles only
  std::string family = "36h11";    ///< apriltag only: tag family (ViSP names, e.g. 36h11)
  std::vector<AprilTagSpec> tags;  ///< apriltag only
  double marker_mm = 0;            ///< charuco only: side of a marker's black square
  std::string dictionary;          ///< charuco only: OpenCV name, e.g. DICT_5X5_100

  /// Number of feature points (circles, inner corners, or 4 corners per tag).
  int pointCount() const;
};

/// One of OpenCV's predefined ArUco dictionaries (cv::aruco::PREDEFINED_DICTIONARY_NAME).
struct ArucoDictionary {
  std::string_view name;  ///< e.g. DICT_5X5_100
  int opencv_id = 0;      ///< the cv::aruco::PREDEFINED_DICTIONARY_NAME value
  int markers = 0;        ///< number of marker ids in it
};

/// The dictionary of that name; nullopt for a name OpenCV 4.6 does not predefine.
std::optional<ArucoDictionary> arucoDictionary(std::string_view name);

/// The valid dictionary names, comma separated (for error messages).
std::string arucoDictionaryNames();

/// Number of markers on a ChArUco board: one per white square, squares_x * squares_y / 2
/// rounded down.
int charucoMarkerCount(const TargetSpec& target);

/// Feature points in the target frame (mm). Asymmetric grid: row i, column j at
/// ((2j + i mod 2) * spacing, i * spacing, 0) (OpenCV's convention). AprilTag: per tag in list
/// order, its 4 corners in ViSP's vpDetectorAprilTag order, centre at the tag origin. ChArUco:
/// the inner corners in OpenCV's corner id order (see the frame above).
std::vector<Eigen::Vector3d> objectPoints(const TargetSpec& target);

/// Parses a target from YAML (the keys of target.yaml). `file` and `key_prefix` only feed error
/// messages. Throws pickcell::InputError naming the key and the reason.
TargetSpec parseTarget(const YAML::Node& node, const std::string& file,
                       const std::string& key_prefix = "");

/// The target as target.yaml text (the keys parseTarget reads; numbers in round-trip form).
std::string targetYaml(const TargetSpec& target);

/// Reads target.yaml. Throws pickcell::InputError.
TargetSpec loadTargetFile(const std::string& path);

}  // namespace pickcell::vision
