// Calibration and work targets: what the board looks like and where its features are.
//
// Object points are in the target frame, in mm, z = 0 on the board surface. Circle grids and
// chessboards follow OpenCV's point order (row-major, patternSize = (cols, rows)), so a detection's
// i-th image point belongs to objectPoints()[i].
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

enum class TargetType { kCirclesAsymmetric, kCirclesSymmetric, kChessboard, kAprilTag };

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
  int rows = 0;  ///< circles or inner corners along the board's y axis
  int cols = 0;  ///< circles or inner corners along the board's x axis
  double spacing_mm = 0;
  double diameter_mm = 0;          ///< circles only
  std::string family = "36h11";    ///< apriltag only: tag family (ViSP names, e.g. 36h11)
  std::vector<AprilTagSpec> tags;  ///< apriltag only

  /// Number of feature points (circles, inner corners, or 4 corners per tag).
  int pointCount() const;
};

/// Feature points in the target frame (mm). Asymmetric grid: row i, column j at
/// ((2j + i mod 2) * spacing, i * spacing, 0) (OpenCV's convention). AprilTag: per tag in list
/// order, its 4 corners in ViSP's vpDetectorAprilTag order, centre at the tag origin.
std::vector<Eigen::Vector3d> objectPoints(const TargetSpec& target);

/// Parses a target from YAML (the keys of target.yaml). `file` and `key_prefix` only feed error
/// messages. Throws pickcell::InputError naming the key and the reason.
TargetSpec parseTarget(const YAML::Node& node, const std::string& file,
                       const std::string& key_prefix = "");

/// Reads target.yaml. Throws pickcell::InputError.
TargetSpec loadTargetFile(const std::string& path);

}  // namespace pickcell::vision
