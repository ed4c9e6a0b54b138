#include "calibration/report_figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "calibration/closed_form.hpp"
#include "vision/overlay.hpp"
#include "vision/pnp.hpp"
#include "vision/target.hpp"

namespace pickcell::calibration::figures {
namespace {

// Figure resolutions: enough cells to see a pattern, few enough to stay a small page.
constexpr int kCoverageColumns = 16;
constexpr int kMapColumns = 24;
constexpr int kMapRows = 16;
constexpr int kDepthBins = 10;
// The p95 residual arrow is drawn about this share of the image width: visible, not crowding.
constexpr double kArrowTargetShare = 0.03;
// Without a configured workspace the box the board covered is grown by this share on each side.
constexpr double kBoxMargin = 0.1;
constexpr double kMinBoxMarginMm = 20;
// Below this share of image cells covered, the lens model is extrapolated in the rest.
constexpr double kMinCoverage = 0.5;

bool isInlier(const Result& result, std::size_t i) {
  return i < result.samples.size() && result.samples[i].used && !result.samples[i].outlier;
}

bool isUsed(const Result& result, std::size_t i) {
  return i < result.samples.size() && result.samples[i].used;
}

std::string num(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

// The image of a target point; for circles the ellipse centre (vision::circleImageCentreShift),
// as the solver predicts it.
Eigen::Vector2d predictedPixel(const vision::CameraIntrinsics& camera,
                               const geometry::Transform& camera_T_target,
                               const Eigen::Vector3d& object_point, double circle_radius_mm) {
  Eigen::Vector3d p = camera_T_target * object_point;
  if (circle_radius_mm > 0 && p.z() > 0) {
    const Eigen::Matrix3d& r = camera_T_target.linear();
    double dx = 0, dy = 0;
    vision::circleImageCentreShift(r(2, 0), r(2, 1), p.z(), circle_radius_mm * circle_radius_mm,
                                   &dx, &dy);
    p += r.col(0) * dx + r.col(1) * dy;
  }
  return vision::project(camera, p);
}

Eigen::Vector3d centroid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : points) sum += p;
  return points.empty() ? sum : Eigen::Vector3d(sum / static_cast<double>(points.size()));
}

std::vector<ViewDirection> viewDirections(const Result& result, const std::vector<Sample>& samples,
                                          const Eigen::Vector3d& board_centre) {
  std::vector<ViewDirection> views;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!isUsed(result, i)) continue;
    const geometry::Transform target_T_camera =
        solvedCameraTTarget(result, samples[i], i).inverse();
    const Eigen::Vector3d to_camera = (target_T_camera.translation() - board_centre).normalized();
    ViewDirection v;
    v.sample = static_cast<int>(i);
    v.image = samples[i].name;
    v.tilt_deg = geometry::radToDeg(std::acos(std::min(1.0, std::abs(to_camera.z()))));
    v.azimuth_deg = geometry::radToDeg(std::atan2(to_camera.y(), to_camera.x()));
    v.outlier = result.samples[i].outlier;
    views.push_back(v);
  }
  return views;
}

std::vector<double> inlierDepths(const Result& result, const std::vector<Sample>& samples,
                                 const Eigen::Vector3d& board_centre) {
  std::vector<double> depths;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (isInlier(result, i)) {
      depths.push_back((solvedCameraTTarget(result, samples[i], i) * board_centre).z());
    }
  }
  return depths;
}

// Eye-to-hand without a configured workspace: where the board's centre went, grown a little.
std::optional<WorkspaceBox> coveredBox(const Result& result, const std::vector<Sample>& samples,
                                       const Eigen::Vector3d& board_centre) {
  if (result.mount != Mount::kEyeToHand) return std::nullopt;
  WorkspaceBox box;
  box.min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  box.max = -box.min;
  int count = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!isInlier(result, i)) continue;
    const Eigen::Vector3d p = samples[i].base_T_flange * result.samples[i].pose_correction *
                              result.robot_T_target * board_centre;
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
    ++count;
  }
  if (count == 0) return std::nullopt;
  const Eigen::Vector3d margin =
      ((box.max - box.min) * kBoxMargin).cwiseMax(Eigen::Vector3d::Constant(kMinBoxMarginMm));
  box.min -= margin;
  box.max += margin;
  box.source = "the volume the board's centre covered in the dataset, grown by " +
               num(100 * kBoxMargin, 0) + " % (at least " + num(kMinBoxMarginMm, 0) + " mm)";
  return box;
}

ErrorMap errorMap(const LabelledCovariance& covariance, const geometry::Transform& base_T_camera,
                  const WorkspaceBox& box, int u_axis, int v_axis, int columns, int rows) {
  ErrorMap map;
  map.u_axis = u_axis;
  map.v_axis = v_axis;
  const int w_axis = 3 - u_axis - v_axis;
  map.at_mm = 0.5 * (box.min(w_axis) + box.max(w_axis));
  map.u_min = box.min(u_axis);
  map.u_max = box.max(u_axis);
  map.v_min = box.min(v_axis);
  map.v_max = box.max(v_axis);
  map.columns = columns;
  map.rows = rows;
  map.min_mm = std::numeric_limits<double>::infinity();
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      Eigen::Vector3d p;
      p(w_axis) = map.at_mm;
      p(u_axis) = map.u_min + (c + 0.5) * (map.u_max - map.u_min) / columns;
      p(v_axis) = map.v_min + (r + 0.5) * (map.v_max - map.v_min) / rows;
      const double sigma = predictedPickErrorMm(covariance, base_T_camera, p, p);
      map.sigma_mm.push_back(sigma);
      map.min_mm = std::min(map.min_mm, sigma);
      map.max_mm = std::max(map.max_mm, sigma);
    }
  }
  return map;
}

// The worst samples: outliers by their error in sigmas, then inliers by RMS.
std::vector<WorstSample> worstSamples(const Dataset& dataset, const DatasetSolve& solve) {
  const Result& result = solve.result;
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < solve.samples.size(); ++i) {
    if (isUsed(result, i)) order.push_back(i);
  }
  const auto badness = [&](std::size_t i) {
    const SampleReport& s = result.samples[i];
    return std::pair(s.outlier ? 1 : 0, s.outlier ? s.pose_error_sigma : s.rms_px);
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return badness(a) > badness(b); });
  order.resize(std::min<std::size_t>(order.size(), kWorstSamples));
  std::vector<WorstSample> worst;
  for (const std::size_t i : order) {
    const SampleReport& s = result.samples[i];
    const DatasetEntry& entry = dataset.entries[static_cast<std::size_t>(solve.index[i])];
    WorstSample w;
    w.sample = static_cast<int>(i);
    w.outlier = s.outlier;
    w.image = entry.image_text;
    w.path = entry.image;
    w.why = s.outlier ? "outlier: pose error " + num(s.pose_error_sigma, 1) + " sigma, " +
                            num(s.pose_correction_mm, 2) + " mm, " +
                            num(s.pose_correction_deg, 3) + " deg"
                      : "RMS " + num(s.rms_px, 3) + " px, max " + num(s.max_px, 3) + " px";
    w.detected = solve.samples[i].image_points;
    w.camera_T_target = solvedCameraTTarget(result, solve.samples[i], i);
    worst.push_back(std::move(w));
  }
  return worst;
}

std::vector<std::string> adviceFor(const Dataset& dataset, const ReportData& data) {
  std::vector<std::string> advice = {std::string(verdictAdvice(data.judgement.verdict))};
  for (const std::string& w : solveWarnings(dataset, data.record)) advice.push_back(w);
  if (data.coverage.covered_fraction < kMinCoverage) {
    advice.push_back("the detected points cover " + num(100 * data.coverage.covered_fraction, 0) +
                     " % of the image cells: the lens model is extrapolated in the rest; add "
                     "views with the board near the image edges and corners");
  }
  if (data.record.outliers > 0) {
    advice.push_back(std::to_string(data.record.outliers) +
                     " samples are outliers (red): check those robot poses (was the robot at "
                     "standstill, is the board loose?) and record them again");
  }
  return advice;
}

double percentile95(std::vector<double> values) {
  if (values.empty()) return 0;
  const std::size_t k = std::min(values.size() - 1, values.size() * 95 / 100);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

}  // namespace

std::optional<WorkspaceBox> boardBox(const Result& result, const std::vector<Sample>& samples,
                                     const std::vector<Eigen::Vector3d>& object_points) {
  return coveredBox(result, samples, centroid(object_points));
}

geometry::Transform solvedCameraTTarget(const Result& result, const Sample& sample,
                                        std::size_t i) {
  const geometry::Transform correction =
      i < result.samples.size() ? result.samples[i].pose_correction
                                : geometry::Transform::Identity();
  return chainCameraTTarget(result.mount, sample.base_T_flange * correction,
                            result.robot_T_camera, result.robot_T_target);
}

std::vector<Residual> residualVectors(const Result& result, const std::vector<Sample>& samples,
                                      const std::vector<Eigen::Vector3d>& object_points,
                                      double circle_radius_mm) {
  std::vector<Residual> residuals;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!isUsed(result, i)) continue;
    const geometry::Transform camera_T_target = solvedCameraTTarget(result, samples[i], i);
    const Sample& s = samples[i];
    for (std::size_t k = 0; k < s.image_points.size() && k < s.object_indices.size(); ++k) {
      const int index = s.object_indices[k];
      if (index < 0 || static_cast<std::size_t>(index) >= object_points.size()) continue;
      Residual r;
      r.detected = s.image_points[k];
      r.error = r.detected - predictedPixel(result.camera, camera_T_target,
                                            object_points[static_cast<std::size_t>(index)],
                                            circle_radius_mm);
      r.sample = static_cast<int>(i);
      r.outlier = result.samples[i].outlier;
      residuals.push_back(r);
    }
  }
  return residuals;
}

double arrowScale(double p95_px, double target_px) {
  if (!(p95_px > 0) || !std::isfinite(p95_px)) return 1;
  const double wanted = target_px / p95_px;
  const double decade = std::pow(10.0, std::floor(std::log10(wanted)));
  for (const double step : {5.0, 2.0, 1.0}) {
    if (step * decade <= wanted) return step * decade;
  }
  return decade;
}

CoverageGrid coverageGrid(const std::vector<Residual>& residuals, int width, int height,
                          int columns, int rows) {
  CoverageGrid grid;
  grid.columns = std::max(1, columns);
  grid.rows = std::max(1, rows);
  grid.cell_width_px = static_cast<double>(width) / grid.columns;
  grid.cell_height_px = static_cast<double>(height) / grid.rows;
  grid.counts.assign(static_cast<std::size_t>(grid.columns * grid.rows), 0);
  if (width <= 0 || height <= 0) return grid;
  for (const Residual& r : residuals) {
    if (r.outlier) continue;
    const int c = static_cast<int>(std::floor(r.detected.x() / grid.cell_width_px));
    const int row = static_cast<int>(std::floor(r.detected.y() / grid.cell_height_px));
    if (c < 0 || c >= grid.columns || row < 0 || row >= grid.rows) continue;
    ++grid.counts[static_cast<std::size_t>(row * grid.columns + c)];
  }
  grid.max_count = *std::max_element(grid.counts.begin(), grid.counts.end());
  const auto covered = std::count_if(grid.counts.begin(), grid.counts.end(),
                                     [](int n) { return n > 0; });
  grid.covered_fraction = static_cast<double>(covered) / static_cast<double>(grid.counts.size());
  return grid;
}

Histogram histogram(const std::vector<double>& values, int bins) {
  Histogram h;
  if (values.empty()) return h;
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  const double span = std::max(*hi - *lo, 1.0);
  // A rounded bin width (1, 2 or 5 times a power of ten) of at least span / bins.
  h.bin_width = 1 / arrowScale(span / std::max(1, bins), 1);
  h.start = std::floor(*lo / h.bin_width) * h.bin_width;
  const int count = static_cast<int>(std::floor((*hi - h.start) / h.bin_width)) + 1;
  h.counts.assign(static_cast<std::size_t>(count), 0);
  for (const double v : values) {
    const int b = std::clamp(static_cast<int>(std::floor((v - h.start) / h.bin_width)), 0,
                             count - 1);
    ++h.counts[static_cast<std::size_t>(b)];
  }
  return h;
}

WorkspaceFigure workspaceFigure(const Result& result, const WorkspaceBox& box, int columns,
                                int rows) {
  WorkspaceFigure figure;
  figure.box = box;
  if (result.mount != Mount::kEyeToHand) {
    figure.note = "eye-in-hand: the camera moves with the flange, so the error is not a map over "
                  "the base frame; the camera origin's 1 sigma is " +
                  num(result.camera_covariance.sigma.head<3>().norm(), 3) + " mm";
    return figure;
  }
  if (!result.camera_covariance.available) {
    figure.note = "the solver's covariance is not available: no error can be predicted";
    return figure;
  }
  figure.available = true;
  figure.camera_origin = result.robot_T_camera.translation();
  figure.maps[0] = errorMap(result.camera_covariance, result.robot_T_camera, box, 0, 1, columns,
                            rows);
  figure.maps[1] = errorMap(result.camera_covariance, result.robot_T_camera, box, 0, 2, columns,
                            rows);
  figure.note = "1-sigma error of a point located through the camera (base_T_camera's "
                "uncertainty), over " + box.source;
  return figure;
}

ReportData buildReportData(const Dataset& dataset, const DatasetSolve& solve,
                           const Judgement& judgement,
                           const std::optional<WorkspaceBox>& workspace) {
  ReportData data;
  data.dataset = dataset.directory.string();
  data.record = solve.record;
  data.judgement = judgement;
  data.image_width = solve.run.size.width > 0 ? solve.run.size.width : solve.result.camera.width;
  data.image_height =
      solve.run.size.height > 0 ? solve.run.size.height : solve.result.camera.height;
  data.camera = solve.result.camera;
  data.object_points = vision::objectPoints(dataset.target);
  data.axis_length_mm = vision::overlayAxisLengthMm(dataset.target);
  const Eigen::Vector3d board_centre = centroid(data.object_points);
  data.residuals = residualVectors(solve.result, solve.samples, data.object_points,
                                   vision::featureRadiusMm(dataset.target));
  std::vector<double> lengths;
  for (const Residual& r : data.residuals) {
    if (!r.outlier) lengths.push_back(r.error.norm());
  }
  data.residual_p95_px = percentile95(lengths);
  data.residual_scale =
      arrowScale(data.residual_p95_px, kArrowTargetShare * std::max(1, data.image_width));
  data.views = viewDirections(solve.result, solve.samples, board_centre);
  data.depth = histogram(inlierDepths(solve.result, solve.samples, board_centre), kDepthBins);
  const int rows = std::max(
      1, static_cast<int>(std::lround(kCoverageColumns * static_cast<double>(data.image_height) /
                                      std::max(1, data.image_width))));
  data.coverage = coverageGrid(data.residuals, data.image_width, data.image_height,
                               kCoverageColumns, rows);
  const std::optional<WorkspaceBox> box =
      workspace ? workspace : coveredBox(solve.result, solve.samples, board_centre);
  if (box) {
    data.workspace = workspaceFigure(solve.result, *box, kMapColumns, kMapRows);
  } else {
    data.workspace = workspaceFigure(solve.result, WorkspaceBox{}, kMapColumns, kMapRows);
    data.workspace.available = false;
    if (solve.result.mount == Mount::kEyeToHand) data.workspace.note = "no inlier sample";
  }
  data.worst = worstSamples(dataset, solve);
  data.advice = adviceFor(dataset, data);
  return data;
}

}  // namespace pickcell::calibration::figures
