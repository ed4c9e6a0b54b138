// The numbers behind the calibration report's figures (report_html.hpp draws them): per-sample
// errors, the residual vectors over the image, the pose coverage (viewing directions, depths,
// image cells), the predicted pick error over the workspace, the verdict with what to do, and
// which samples are the worst. Built from a solve and its dataset; pure: no files, no clock (the
// worst samples' images are named here and read by the writer).
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "calibration/verdict.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration::figures {

/// One detected point: where it was found and detected minus predicted at the solution (px).
struct Residual {
  Eigen::Vector2d detected = Eigen::Vector2d::Zero();
  Eigen::Vector2d error = Eigen::Vector2d::Zero();
  int sample = 0;  ///< index into DatasetSolve::samples
  bool outlier = false;
};

/// Where the camera was seen from the board: the angle between the board normal and the line
/// from the board's centre to the camera (tilt), and that line's direction about the normal
/// (azimuth, from the board's x axis towards its y axis).
struct ViewDirection {
  int sample = 0;
  std::string image;
  double tilt_deg = 0;
  double azimuth_deg = 0;
  bool outlier = false;
};

/// Counts in equal bins from `start`.
struct Histogram {
  double start = 0;
  double bin_width = 1;
  std::vector<int> counts;
};

/// Detected points of the inlier samples per image cell, row-major from the top left.
struct CoverageGrid {
  int columns = 0;
  int rows = 0;
  double cell_width_px = 0;
  double cell_height_px = 0;
  std::vector<int> counts;
  int max_count = 0;
  double covered_fraction = 0;  ///< cells holding at least one point
};

/// The box the pick error is predicted over (base frame, mm), and where it came from.
struct WorkspaceBox {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  std::string source;  ///< e.g. "the configured workspace"
};

/// The predicted 1-sigma pick error (predictedPickErrorMm at each point) on one plane of the
/// box: axes `u` and `v` of the base frame (0 = x, 1 = y, 2 = z), the third fixed at `at_mm`.
struct ErrorMap {
  int u_axis = 0;
  int v_axis = 1;
  double at_mm = 0;
  double u_min = 0, u_max = 0, v_min = 0, v_max = 0;
  int columns = 0;
  int rows = 0;
  std::vector<double> sigma_mm;  ///< row-major, row 0 at v_min
  double min_mm = 0;
  double max_mm = 0;
};

struct WorkspaceFigure {
  bool available = false;
  std::string note;  ///< why not, or what it shows
  WorkspaceBox box;
  std::array<ErrorMap, 2> maps;  ///< x-y at the box's middle z, x-z at its middle y
  Eigen::Vector3d camera_origin = Eigen::Vector3d::Zero();  ///< base frame
};

/// A sample shown as an overlay: its image with the detected and the reprojected points.
struct WorstSample {
  int sample = 0;  ///< index into DatasetSolve::samples
  std::string image;  ///< as in poses.csv
  std::filesystem::path path;  ///< as opened
  std::string why;  ///< e.g. "outlier, 9.1 sigma" or "highest RMS, 0.21 px"
  bool outlier = false;  ///< an outlier (its overlay's band red), else an inlier (green)
  std::vector<Eigen::Vector2d> detected;
  geometry::Transform camera_T_target = geometry::Transform::Identity();
};

struct ReportData {
  std::string dataset;  ///< the dataset directory
  CalibrationRecord record;
  Judgement judgement;
  std::vector<std::string> advice;  ///< what to do, one sentence each (the verdict's first)
  int image_width = 0;
  int image_height = 0;
  std::vector<Residual> residuals;
  double residual_scale = 1;  ///< arrows are drawn this many times their length
  double residual_p95_px = 0;
  std::vector<ViewDirection> views;
  Histogram depth;  ///< board centre's z in the camera (mm), inlier samples
  CoverageGrid coverage;
  WorkspaceFigure workspace;
  std::vector<WorstSample> worst;
  vision::CameraIntrinsics camera;             ///< the solved intrinsics
  std::vector<Eigen::Vector3d> object_points;  ///< the target's, for the overlays
  double axis_length_mm = 0;
};

/// How many worst samples the report shows.
constexpr int kWorstSamples = 4;

/// The report's numbers for a successful solve (`solve.result.status` kSuccess) of `dataset`,
/// judged as `judgement`. `workspace` absent: the box the board's origin covered (eye-to-hand).
ReportData buildReportData(const Dataset& dataset, const DatasetSolve& solve,
                           const Judgement& judgement, const std::optional<WorkspaceBox>& workspace);

/// Eye-to-hand: the box the board's centre covered over the inlier samples (base frame), grown
/// by a margin; nullopt eye-in-hand or without an inlier. What the pick error is predicted over
/// when no workspace is configured (pickcell calibrate).
std::optional<WorkspaceBox> boardBox(const Result& result, const std::vector<Sample>& samples,
                                     const std::vector<Eigen::Vector3d>& object_points);

/// The solved camera_T_target of sample `i` (through its pose correction).
geometry::Transform solvedCameraTTarget(const Result& result, const Sample& sample,
                                        std::size_t i);

/// Residual vectors of every detected point of the used samples (outliers marked).
std::vector<Residual> residualVectors(const Result& result, const std::vector<Sample>& samples,
                                      const std::vector<Eigen::Vector3d>& object_points,
                                      double circle_radius_mm);

/// The arrow magnification for residuals whose 95th percentile is `p95_px`: 1, 2 or 5 times a
/// power of ten, so the p95 arrow is drawn about `target_px` long (at most that).
double arrowScale(double p95_px, double target_px);

/// Coverage of an image of `width` x `height` by the inlier points, in `columns` x `rows` cells.
CoverageGrid coverageGrid(const std::vector<Residual>& residuals, int width, int height,
                          int columns, int rows);

/// Bins `values` in about `bins` bins of a rounded width; empty values: no bins.
Histogram histogram(const std::vector<double>& values, int bins);

/// The predicted pick error on the box's two middle planes; not available without a
/// covariance or eye-in-hand (note says why).
WorkspaceFigure workspaceFigure(const Result& result, const WorkspaceBox& box, int columns,
                                int rows);

}  // namespace pickcell::calibration::figures
