// Pieces of the detector that are tested on their own. Not part of the public contract.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::vision::internal {

/// A grid detector's points in its own row-major labelling (rows x cols).
struct GridLabelling {
  std::vector<Eigen::Vector2d> points;
  bool ok = false;
  std::string failure;
};

/// The detection of a labelling: found with its points in objectPoints() order (object index i
/// for point i), or not found with its failure.
Detection detectionOf(const GridLabelling& labelling);

/// Applies the order rule of detector.hpp to `points` (some row-major labelling of a rows x cols
/// grid of `target`, e.g. findCirclesGrid's) and returns them in objectPoints() order. `gray`
/// (optional) lets a chessboard's square colours decide where they can.
GridLabelling canonicalGridOrder(const std::vector<Eigen::Vector2d>& points,
                                 const TargetSpec& target, double ambiguity_margin_deg,
                                 const cv::Mat* gray = nullptr);

/// How well a labelling (row-major, rows x cols, in objectPoints() order) fits the layout
/// locally: each 3 x 3 window of grid points (2 x n on two-row grids) against its own homography
/// from the object points (detector_layout.cpp).
struct LayoutFit {
  double worst_ratio = 0;  ///< the worst window's largest residual / that window's spacing
  double worst_px = 0;     ///< that residual, pixels
  int row = 0;             ///< the worst window's first row and column
  int col = 0;
};
LayoutFit localLayoutFit(const std::vector<Eigen::Vector2d>& image,
                         const std::vector<Eigen::Vector3d>& object, int rows, int cols);

/// The largest LayoutFit::worst_ratio of an image of the layout. Lens distortion up to |k1| 0.3
/// with the board filling the frame stays below 0.03 (tests/vision/test_detector_hard.cpp); a
/// swapped point, a shifted or swapped row or a point 0.4 spacings off give 0.5 or more. The
/// headroom is for blob centres from a coarse pyramid level (a pixel or two off at full
/// resolution), which are checked before they are refined.
inline constexpr double kMaxLocalLayoutRatio = 0.2;

/// Homography src -> dst (normalised DLT, least squares, >= 4 points); false when degenerate.
bool fitHomography(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
                   Eigen::Matrix3d* h);

/// The homography (board mm -> image) of the 3 x 3 window of grid points at object point 0: the
/// board near that corner, undisturbed by the lens distortion elsewhere. `fallback` when the fit
/// fails.
Eigen::Matrix3d cornerHomography(const std::vector<Eigen::Vector2d>& image,
                                 const std::vector<Eigen::Vector3d>& object, int rows, int cols,
                                 const Eigen::Matrix3d& fallback);

/// Refines coarse circle centres. `diameters_px` are rough blob diameters (<= 0: unknown).
/// `dark` is the feature polarity (dark circles on a light board). A centre that cannot be
/// refined (no clean window around it) is returned as given; `unrefined` (optional) counts them.
std::vector<Eigen::Vector2d> refineCircleCentres(const cv::Mat& gray,
                                                 const std::vector<Eigen::Vector2d>& coarse,
                                                 const std::vector<double>& diameters_px, bool dark,
                                                 CentreRefinement method, int* unrefined = nullptr);

/// Chessboard detection, coarse to fine (detector_chessboard.cpp).
Detection detectChessboard(const cv::Mat& gray, const TargetSpec& target,
                           const DetectorOptions& options);

/// The number of chessboard-like X-junctions in an 8-bit image (saddles of the grey level whose
/// surrounding ring is point-symmetric with >= ~10 grey levels of contrast): the chessboard
/// search's pre-check. Counted on the image halved while its shorter side stays >= 480 px
/// (960 x 600 for 1920 x 1200), where squares need ~5 px.
int saddlePointCount(const cv::Mat& gray);
/// Two refinements of a clean chessboard corner (windows of a third and a sixth of the square)
/// agree to within noise; one crossed by a highlight edge or a line does not. A corner is left out
/// when they differ by more than the larger of these: a floor (pixels) and a multiple of the
/// median over the board's corners.
inline constexpr double kMinJunctionDisagreementLimitPx = 0.25;
inline constexpr double kJunctionDisagreementPerMedian = 5.0;
/// The same for a corner's asymmetry (detector_junctions.cpp: the window's odd part beyond a
/// linear ramp, over its grey-level range).
inline constexpr double kMinJunctionAsymmetryLimit = 0.05;
struct JunctionCheck {
  int dropped = 0;                  ///< corners left out
  double limit_px = 0;              ///< the disagreement limit used
  double asymmetry_limit = 0;       ///< the asymmetry limit used
  double worst_kept_px = 0;         ///< the largest disagreement among the corners kept
  double worst_kept_asymmetry = 0;  ///< the largest asymmetry among the corners kept
};
/// Refines every corner of a found chessboard `detection` (all points, objectPoints() order) and
/// leaves out those that are no clean junction; more than a quarter left out refuses the view
/// (found false, failure set). Other detections are left as they are.
JunctionCheck checkJunctions(const cv::Mat& gray, const TargetSpec& target, Detection* detection);
/// The fewest junctions saddlePointCount() may report for a board of `target` to be searched.
int minSaddlePoints(const TargetSpec& target);

/// AprilTag detection through ViSP (detector_apriltag_visp.cpp, compiled as C++17).
Detection detectAprilTags(const cv::Mat& gray, const TargetSpec& target);

/// ChArUco corners through OpenCV's aruco module (detector_charuco.cpp): the visible inner
/// corners, object_indices = OpenCV's corner ids; at least 6, not on one line.
Detection detectCharuco(const cv::Mat& gray, const TargetSpec& target);

}  // namespace pickcell::vision::internal
