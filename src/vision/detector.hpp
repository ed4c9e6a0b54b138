// Finds a target's feature points in a greyscale image with sub-pixel accuracy.
//
// Point order (the rule that pairs image point i with objectPoints(target)[object_indices[i]]):
// - The target frame is right-handed with z into the board, so a board seen from its front has
//   its x and y axes imaged with the same handedness as the image's u and v axes. A labelling
//   that images them mirrored is a mirror of the true one and is replaced by its mirror.
// - Where the feature layout maps onto itself under a rotation (symmetric circle grids and
//   chessboards: 180 degrees, and 90 degrees too when rows == cols; asymmetric grids with an even
//   number of rows: 180 degrees), the image cannot tell the rotations apart. Among the rotations
//   the labelling is chosen whose board x axis, imaged at the board centre, points closest to +u
//   (image right). If that axis is within `ambiguity_margin_deg` of the direction where two
//   rotations tie (vertical for 180-degree symmetry, the diagonals for 90-degree symmetry), the
//   image is rejected ("ambiguous point order"). Consequently such a board's frame is defined by
//   how it appears: keep its x axis within +-70 degrees (+-25 for square grids) of image right.
// - Asymmetric grids with an odd number of rows (e.g. OpenCV's 4 x 11) have no such rotation:
//   their order is always the true one.
// - Chessboards with rows + cols odd (e.g. 9 x 6 inner corners) are not colour-symmetric under the
//   half turn: the labelling is taken whose square at object point 0's +x +y side has the colour
//   of the board's corner squares, i.e. differs from the paper (the board margin a quarter square
//   beyond the corner squares; where no margin is visible, the paper is taken as the light
//   colour). Only when the colours are unclear does the angle rule above apply.
// - AprilTags carry their identity and orientation in their code: no ambiguity.
// A final check fits the layout locally: every 3 x 3 neighbourhood of the ordered points must be
// the image of its object points under a homography (to a few percent of the spacing), which
// lens distortion keeps (tested to |k1| 0.3) and a wrong labelling breaks; it is rejected.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "vision/target.hpp"

namespace pickcell::vision {

struct Detection {
  bool found = false;
  /// Why the target was not used, when found is false (not found, ambiguous order, ...).
  std::string failure;
  std::vector<Eigen::Vector2d> image_points;  ///< pixels
  std::vector<int> object_indices;            ///< index into objectPoints(target), per image point
  /// Circle grids: the pyramid level the grid was found on (0: the image itself; n: downscaled
  /// 2^n times). The points are refined on the full image whatever the level.
  int search_level = 0;
};

/// How circle centres are refined after cv::findCirclesGrid's coarse blob centres.
enum class CentreRefinement {
  kNone,        ///< the blob detector's centres as they are (for comparison only)
  kCentroid,    ///< background-corrected grey-level centroid in a window around each blob
  kEllipseFit,  ///< ellipse fitted to sub-pixel edge points (mid-level crossings along rays)
};

struct DetectorOptions {
  /// The ellipse fit measured best on rendered images (see tests/vision/test_detector.cpp).
  CentreRefinement refinement = CentreRefinement::kEllipseFit;
  /// Reject when the board x axis is within this angle of a direction where two symmetric
  /// labellings tie (see the order rule above).
  double ambiguity_margin_deg = 20.0;
  /// Circle grids: how many 2x-downscaled (pyrDown) copies of the image are searched for the
  /// grid before the image itself, coarsest first; centres are always refined on the full image.
  /// -1: automatic (as many as keep the smaller image side >= 240 px, at most 3; 2 for
  /// 1920 x 1200). 0: search the full image only. Circles too small on a level (under ~2-3 px
  /// across there) are found on the finer ones, at extra cost.
  int pyramid_levels = -1;
  /// Search coarse to fine and skip what cannot hold the target (README "Targets and
  /// detection"): chessboards are first searched on a downscaled image and refined on the full
  /// one; an image with too few chessboard-like junctions, or too few blob-like spots for the
  /// circles, is reported not found without the slow searches. false: only the slow, thorough
  /// search of every level (for comparison; the same boards, ~10-30 times slower).
  bool coarse_to_fine = true;
};

/// Detects the target in an 8-bit greyscale image. Dark-on-light and light-on-dark both work.
/// A symmetric grid or chessboard whose point order cannot be told from its 180-degree rotation
/// comes back not found, with the reason, rather than with a possibly flipped order.
/// Never throws for bad images: an empty or non-8-bit image comes back not found.
Detection detectTarget(const cv::Mat& gray, const TargetSpec& target);
Detection detectTarget(const cv::Mat& gray, const TargetSpec& target,
                       const DetectorOptions& options);

/// The ids of every AprilTag of `family` (ViSP's names, e.g. "36h11") found in an 8-bit
/// greyscale image, once per sighting; nullopt for a family ViSP does not know. For finding out
/// which tag a board carries.
std::optional<std::vector<int>> detectAprilTagIds(const cv::Mat& gray, const std::string& family);

}  // namespace pickcell::vision
