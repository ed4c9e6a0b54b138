#include "calibration/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>
#include <vector>

#include "calibration/dataset.hpp"
#include "geometry/pose_convention.hpp"
#include "io/yaml_write.hpp"

namespace pickcell::calibration::report {
namespace {

// The calibration file: top-level keys and their values are blocks, anything deeper one line.
constexpr int kCalibrationBlockLevels = 2;
// The summary says how many images were lost, and why, from this share of the dataset on (a
// fifth: beyond that the views left may no longer cover the depth and tilts planned).
constexpr double kLostViewsShare = 0.2;
constexpr std::size_t kLostViewsReasons = 3;  ///< the most common reasons listed

Document xyzRpyValue(const geometry::Transform& a_T_b) {
  const geometry::XyzRpy p = geometry::toXyzMmRpyDeg(a_T_b);
  return {{"x", p.x_mm},        {"y", p.y_mm},          {"z", p.z_mm},
          {"roll", p.roll_deg}, {"pitch", p.pitch_deg}, {"yaw", p.yaw_deg}};
}

Document sampleValue(const SampleRecord& s) {
  Document v = {{"image", s.image}, {"status", std::string(sampleStatusName(s.status))}};
  if (!s.reason.empty()) v["reason"] = s.reason;
  if (s.status != SampleStatus::kRejected) {
    v["rms_px"] = s.rms_px;
    v["max_px"] = s.max_px;
    v["correction_mm"] = s.correction_mm;
    v["correction_deg"] = s.correction_deg;
    v["error_sigma"] = s.error_sigma;
  }
  return v;
}

Document verifiedSampleValue(const VerifiedSample& s) {
  Document v = {{"image", s.image}};
  const Document error = poseErrorValue(s.error);  // a named object: items() only views it
  for (const auto& [key, value] : error.items()) v[key] = value;
  v["pnp_rms_px"] = s.pnp_rms_px;
  v["recorded"] = xyzRpyValue(s.recorded);
  v["predicted"] = xyzRpyValue(s.predicted);
  return v;
}

Document listValue(const Eigen::Vector3d& v) {
  return Document::array({v.x(), v.y(), v.z()});
}

// sqrt(trace) totals, then, when known, the 1 sigma per axis (LabelledCovariance::sigma: along
// the axes of the camera pose's reference frame, mm and deg), so that what a solve showed is
// still known after the file is read back (the largest per-axis sigma cannot be had from the
// totals). From the solve's covariance, else as read from a file.
Document uncertaintyValue(const CalibrationRecord& r) {
  Document u = {{"camera_mm", r.camera_sigma_mm}, {"camera_deg", r.camera_sigma_deg}};
  const std::optional<Eigen::Matrix<double, 6, 1>> axes =
      r.camera_covariance.available ? std::optional(r.camera_covariance.sigma)
                                    : r.camera_axis_sigma;
  if (axes) {
    u["camera_axes_mm"] = listValue(axes->head<3>());
    u["camera_axes_deg"] = listValue(axes->tail<3>());
  }
  return u;
}

std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, v);
  return buffer;
}

// Left-aligned text cell of a given width (longer texts are kept whole).
std::string pad(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : s + std::string(width - s.size(), ' ');
}
std::string padLeft(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : std::string(width - s.size(), ' ') + s;
}

std::string poseLine(const geometry::Transform& a_T_b) {
  const geometry::XyzRpy p = geometry::toXyzMmRpyDeg(a_T_b);
  return "x " + fixed(p.x_mm, 3) + "  y " + fixed(p.y_mm, 3) + "  z " + fixed(p.z_mm, 3) +
         " mm   roll " + fixed(p.roll_deg, 4) + "  pitch " + fixed(p.pitch_deg, 4) + "  yaw " +
         fixed(p.yaw_deg, 4) + " deg";
}


// The reason's general part: up to the first ';' or '(' (per-image details follow those).
std::string reasonKind(const std::string& reason) {
  const std::size_t end = reason.find_first_of(";(");
  std::string kind = reason.substr(0, end);
  while (!kind.empty() && kind.back() == ' ') kind.pop_back();
  return kind.empty() ? reason : kind;
}

// Columns: the image name, status, then numbers right-aligned in columns as wide as their widest
// value or heading, always two spaces apart, so no value can run into the next.
std::string sampleTable(const std::vector<SampleRecord>& samples) {
  const std::vector<std::string> headings = {"rms_px", "max_px", "corr_mm", "corr_deg", "sigma"};
  std::vector<std::vector<std::string>> cells;
  std::vector<std::size_t> widths;
  for (const auto& h : headings) widths.push_back(h.size());
  std::size_t name_width = 5;
  for (const auto& s : samples) {
    name_width = std::max(name_width, s.image.size());
    cells.push_back({fixed(s.rms_px, 3), fixed(s.max_px, 3), fixed(s.correction_mm, 3),
                     fixed(s.correction_deg, 4), fixed(s.error_sigma, 2)});
    if (s.status == SampleStatus::kRejected) continue;
    for (std::size_t c = 0; c < widths.size(); ++c) {
      widths[c] = std::max(widths[c], cells.back()[c].size());
    }
  }
  std::string out = "\n  " + pad("image", name_width) + "  " + pad("status", 8);
  for (std::size_t c = 0; c < widths.size(); ++c) out += "  " + padLeft(headings[c], widths[c]);
  out += "\n";
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    out += "  " + pad(s.image, name_width) + "  " + pad(std::string(sampleStatusName(s.status)), 8);
    if (s.status == SampleStatus::kRejected) {
      out += "  " + s.reason + "\n";
      continue;
    }
    for (std::size_t c = 0; c < widths.size(); ++c) out += "  " + padLeft(cells[i][c], widths[c]);
    if (!s.reason.empty()) out += "  " + s.reason;
    out += "\n";
  }
  return out;
}

// When many images were not detected, how many and why, near the top where it is seen.
std::string lostViews(const CalibrationRecord& r) {
  std::vector<std::pair<std::string, int>> kinds;  // in order of first appearance
  int lost = 0;
  for (const auto& s : r.samples) {
    if (s.status != SampleStatus::kRejected) continue;
    ++lost;
    const std::string kind = reasonKind(s.reason);
    auto it = std::find_if(kinds.begin(), kinds.end(), [&](const auto& k) { return k.first == kind; });
    if (it == kinds.end()) {
      kinds.emplace_back(kind, 1);
    } else {
      ++it->second;
    }
  }
  if (r.total <= 0 || lost < kLostViewsShare * r.total) return "";
  std::stable_sort(kinds.begin(), kinds.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  std::string out = "  NOT USED         " + std::to_string(lost) + " of " + std::to_string(r.total) +
                    " images (" + fixed(100.0 * lost / r.total, 0) +
                    " %) were not detected; the result rests on the other " +
                    std::to_string(r.total - lost) + ":\n";
  const std::size_t shown = std::min<std::size_t>(kinds.size(), kLostViewsReasons);
  for (std::size_t k = 0; k < shown; ++k) {
    out += "                   " + padLeft(std::to_string(kinds[k].second), 4) + " x " +
           kinds[k].first + "\n";
  }
  if (kinds.size() > shown) {
    int others = 0;
    for (std::size_t k = shown; k < kinds.size(); ++k) others += kinds[k].second;
    out += "                   " + padLeft(std::to_string(others), 4) + " x other reasons (" +
           "see the table below)\n";
  }
  return out;
}

}  // namespace

Document transformValue(const geometry::Transform& a_T_b) {
  Document matrix = Document::array();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) matrix.push_back(a_T_b.matrix()(r, c));
  }
  return {{"matrix", std::move(matrix)}, {"xyz_mm_rpy_deg", xyzRpyValue(a_T_b)}};
}

Document cameraValue(const vision::CameraIntrinsics& camera) {
  Document distortion = Document::array();
  for (double k : camera.distortion) distortion.push_back(k);
  return {{"width", camera.width},
          {"height", camera.height},
          {"fx", camera.fx},
          {"fy", camera.fy},
          {"cx", camera.cx},
          {"cy", camera.cy},
          {"distortion", std::move(distortion)},
          {"calibrated", camera.calibrated}};
}

Document poseErrorValue(const PoseError& e) {
  return {{"x", e.x_mm},
          {"y", e.y_mm},
          {"z", e.z_mm},
          {"roll", e.roll_deg},
          {"pitch", e.pitch_deg},
          {"yaw", e.yaw_deg},
          {"position_mm", e.position_mm},
          {"rotation_deg", e.rotation_deg}};
}

Document calibrationDocument(const CalibrationRecord& r) {
  Document doc = {{"format", "pickcell-calibration-1"}, {"mount", std::string(mountName(r.mount))}};
  doc[std::string(cameraKey(r.mount))] = transformValue(r.robot_T_camera);
  doc[std::string(targetKey(r.mount))] = transformValue(r.robot_T_target);
  doc["camera"] = cameraValue(r.camera);
  doc["intrinsics_mode"] = std::string(intrinsicsModeName(r.intrinsics_mode));
  doc["rms_px"] = r.rms_px;
  doc["counts"] = {
      {"total", r.total}, {"detected", r.detected}, {"used", r.used}, {"outliers", r.outliers}};
  doc["robot_sigma"] = {{"mm", r.robot_sigma_mm}, {"deg", r.robot_sigma_deg}};
  doc["uncertainty"] = uncertaintyValue(r);
  doc["solver"] = {{"seconds", r.solve_seconds}, {"iterations", r.iterations}};
  doc["dataset"] = r.dataset;
  Document samples = Document::array();
  for (const auto& s : r.samples) samples.push_back(sampleValue(s));
  doc["samples"] = std::move(samples);
  return doc;
}

std::string calibrationYaml(const CalibrationRecord& record) {
  return io::yaml_write::toYaml(calibrationDocument(record), kCalibrationBlockLevels);
}

Document verifyDocument(const VerifyReport& report) {
  Document doc = {{"mode", report.mode}};
  if (!report.calibration.empty()) doc["calibration"] = report.calibration;
  doc["mount"] = std::string(mountName(report.mount));
  Document samples = Document::array();
  Document skipped = Document::array();
  for (const auto& s : report.samples) {
    if (s.ok) {
      samples.push_back(verifiedSampleValue(s));
    } else {
      skipped.push_back({{"image", s.image}, {"reason", s.reason}});
    }
  }
  doc["samples"] = std::move(samples);
  doc["skipped"] = std::move(skipped);
  doc["count"] = report.stats.count;
  doc["max_abs"] = poseErrorValue(report.stats.max_abs);
  doc["rms"] = poseErrorValue(report.stats.rms);
  return doc;
}

std::string calibrationSummary(const CalibrationRecord& r) {
  std::string out;
  out += "Calibration (" + std::string(mountName(r.mount)) + ", intrinsics " +
         std::string(intrinsicsModeName(r.intrinsics_mode)) + ")\n";
  out += "  samples          " + std::to_string(r.total) + " total, " + std::to_string(r.detected) +
         " detected, " + std::to_string(r.used) + " used, " + std::to_string(r.outliers) +
         " outliers\n";
  out += lostViews(r);
  out += "  " + pad(std::string(cameraKey(r.mount)), 17) + poseLine(r.robot_T_camera) + "\n";
  if (r.camera_sigma_mm > 0 || r.camera_sigma_deg > 0) {
    out += "  " + pad("  1-sigma", 17) + fixed(r.camera_sigma_mm, 3) + " mm, " +
           fixed(r.camera_sigma_deg, 4) + " deg\n";
  }
  out += "  " + pad(std::string(targetKey(r.mount)), 17) + poseLine(r.robot_T_target) + "\n";
  const auto& c = r.camera;
  out += "  camera           " + std::to_string(c.width) + "x" + std::to_string(c.height) +
         "  fx " + fixed(c.fx, 2) + "  fy " + fixed(c.fy, 2) + "  cx " + fixed(c.cx, 2) + "  cy " +
         fixed(c.cy, 2) + "\n";
  out += "  distortion       k1 " + fixed(c.distortion[0], 5) + "  k2 " +
         fixed(c.distortion[1], 5) + "  p1 " + fixed(c.distortion[2], 5) + "  p2 " +
         fixed(c.distortion[3], 5) + "  k3 " + fixed(c.distortion[4], 5) + "\n";
  out += "  reprojection     " + fixed(r.rms_px, 3) + " px RMS\n";
  out += "  robot noise      " + fixed(r.robot_sigma_mm, 3) + " mm, " +
         fixed(r.robot_sigma_deg, 4) + " deg (1 sigma)\n";
  out += "  solver           " + fixed(r.solve_seconds, 2) + " s, " + std::to_string(r.iterations) +
         " iterations\n";

  for (const auto* covariance : {&r.camera_covariance, &r.target_covariance}) {
    if (covariance->available) out += "\n" + formatCovariance(*covariance);
  }

  out += sampleTable(r.samples);
  return out;
}

std::string verifyTable(const VerifyReport& report) {
  std::string out;
  std::size_t name_width = 7;
  for (const auto& s : report.samples) name_width = std::max(name_width, s.image.size());
  out += "Accuracy check (" +
         std::string(report.mode == "leave_one_out" ? "leave-one-out" : "held-out samples") + ", " +
         std::string(mountName(report.mount)) + "): predicted minus recorded flange pose\n\n";
  out += "  " + pad("image", name_width) +
         "    dx_mm    dy_mm    dz_mm  droll_deg  dpitch_deg  dyaw_deg    |dp|_mm  angle_deg\n";
  const auto row = [&](const std::string& name, const PoseError& e) {
    return "  " + pad(name, name_width) + padLeft(fixed(e.x_mm, 3), 9) +
           padLeft(fixed(e.y_mm, 3), 9) + padLeft(fixed(e.z_mm, 3), 9) +
           padLeft(fixed(e.roll_deg, 4), 11) + padLeft(fixed(e.pitch_deg, 4), 12) +
           padLeft(fixed(e.yaw_deg, 4), 10) + padLeft(fixed(e.position_mm, 3), 11) +
           padLeft(fixed(e.rotation_deg, 4), 11) + "\n";
  };
  for (const auto& s : report.samples) {
    if (s.ok) {
      out += row(s.image, s.error);
    } else {
      out += "  " + pad(s.image, name_width) + "    skipped: " + s.reason + "\n";
    }
  }
  out += "  " + std::string(name_width + 82, '-') + "\n";
  out += row("max |e|", report.stats.max_abs);
  out += row("RMS", report.stats.rms);

  // The research report's Table 1 layout, one row per quantity.
  out += "\n  over " + std::to_string(report.stats.count) + " samples   max |error|        RMS\n";
  const auto& m = report.stats.max_abs;
  const auto& q = report.stats.rms;
  const std::pair<const char*, std::pair<double, double>> rows[] = {
      {"x (mm)       ", {m.x_mm, q.x_mm}},
      {"y (mm)       ", {m.y_mm, q.y_mm}},
      {"z (mm)       ", {m.z_mm, q.z_mm}},
      {"Roll (deg)   ", {m.roll_deg, q.roll_deg}},
      {"Pitch (deg)  ", {m.pitch_deg, q.pitch_deg}},
      {"Yaw (deg)    ", {m.yaw_deg, q.yaw_deg}},
      {"position (mm)", {m.position_mm, q.position_mm}},
      {"angle (deg)  ", {m.rotation_deg, q.rotation_deg}},
  };
  for (const auto& [name, values] : rows) {
    out += "  " + std::string(name) + padLeft(fixed(values.first, 4), 17) +
           padLeft(fixed(values.second, 4), 11) + "\n";
  }
  return out;
}

}  // namespace pickcell::calibration::report
