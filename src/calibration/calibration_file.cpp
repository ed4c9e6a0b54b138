#include "calibration/calibration_file.hpp"

#include <unistd.h>

#include <array>
#include <cstdio>
#include <ctime>
#include <optional>
#include <string>
#include <utility>

#include <yaml-cpp/yaml.h>
#include <Eigen/Core>

#include "calibration/dataset.hpp"
#include "calibration/detection_cache.hpp"
#include "calibration/report.hpp"
#include "geometry/pose_convention.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "io/yaml_write.hpp"
#include "vision/image_io.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using io::yaml_read::MapReader;

constexpr std::string_view kFormat = "pickcell-calibration-1";
// The calibration file: top-level keys and their values are blocks, anything deeper one line
// (as report::calibrationYaml).
constexpr int kCalibrationBlockLevels = 2;

// The provenance keys and their fields, in the file's order.
using ProvenanceField = std::pair<const char*, std::string Provenance::*>;
constexpr std::array<ProvenanceField, 4> kProvenanceKeys = {{
    {"created", &Provenance::created},
    {"pickcell_version", &Provenance::pickcell_version},
    {"host", &Provenance::host},
    {"dataset_hash", &Provenance::dataset_hash},
}};

std::string utcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

std::string hostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return "";
  return name;
}

// Absent keys are unknown (files before these fields); present ones must be text.
Provenance readProvenance(const MapReader& map) {
  Provenance p;
  for (const auto& [key, field] : kProvenanceKeys) p.*field = map.optionalText(key).value_or("");
  return p;
}

// A transform entry: `matrix` is authoritative; `xyz_mm_rpy_deg` alone also works (hand-written
// files), and when both are there they must agree, so an edit of one is not silently ignored.
geometry::Transform readTransform(const MapReader& parent, std::string_view key) {
  const MapReader map = parent.map(key);
  map.allowOnly({"matrix", "xyz_mm_rpy_deg"});
  if (!map.has("matrix") && !map.has("xyz_mm_rpy_deg")) {
    map.fail("matrix", "is missing (16 numbers row-major, mm; or give xyz_mm_rpy_deg)");
  }
  std::optional<geometry::Transform> from_matrix;
  if (map.has("matrix")) {
    const std::vector<double> m = map.numbers("matrix", 16);
    try {
      from_matrix = geometry::fromValues(geometry::PoseConvention::kMatrix, m);
    } catch (const std::invalid_argument& e) {
      map.fail("matrix", std::string("is invalid: ") + e.what());
    }
  }
  if (!map.has("xyz_mm_rpy_deg")) return *from_matrix;
  const MapReader p = map.map("xyz_mm_rpy_deg");
  p.allowOnly({"x", "y", "z", "roll", "pitch", "yaw"});
  const geometry::Transform from_rpy =
      geometry::fromXyzMmRpyDeg({p.number("x"), p.number("y"), p.number("z"), p.number("roll"),
                                 p.number("pitch"), p.number("yaw")});
  if (!from_matrix) return from_rpy;
  if (geometry::translationDistance(*from_matrix, from_rpy) > 1e-3 ||
      geometry::rotationAngleDeg(*from_matrix, from_rpy) > 1e-4) {
    map.fail("xyz_mm_rpy_deg",
             "disagrees with 'matrix'; after editing one, delete the other (matrix wins when both "
             "agree)");
  }
  return *from_matrix;
}

double nonNegative(const MapReader& map, std::string_view key) {
  const double v = map.number(key);
  if (v < 0) map.fail(key, "is negative, expected a value >= 0");
  return v;
}

int count(const MapReader& map, std::string_view key) {
  const int v = map.integer(key);
  if (v < 0) map.fail(key, "is negative, expected a count >= 0");
  return v;
}

// Three per-axis 1-sigmas (uncertainty.camera_axes_mm / camera_axes_deg): a list of 3 numbers,
// none negative.
Eigen::Vector3d axisSigmas(const MapReader& map, std::string_view key) {
  const std::vector<double> v = map.numbers(key, 3);
  for (double x : v) {
    if (x < 0) map.fail(key, "has a negative entry, expected 3 values >= 0 (1 sigma per axis)");
  }
  return {v[0], v[1], v[2]};
}

// The per-axis sigmas come together (files before them have neither): tx, ty, tz in mm, then
// rx, ry, rz in deg, as LabelledCovariance::sigma.
std::optional<Eigen::Matrix<double, 6, 1>> readAxisSigmas(const MapReader& u) {
  const bool mm = u.has("camera_axes_mm");
  const bool deg = u.has("camera_axes_deg");
  if (!mm && !deg) return std::nullopt;
  if (!mm || !deg) {
    u.fail(mm ? "camera_axes_deg" : "camera_axes_mm",
           "is missing; camera_axes_mm and camera_axes_deg come together (or delete both)");
  }
  Eigen::Matrix<double, 6, 1> sigma;
  sigma << axisSigmas(u, "camera_axes_mm"), axisSigmas(u, "camera_axes_deg");
  return sigma;
}

// format and mount, then the keys allowed for that mount.
Mount readFormatAndMount(const MapReader& map) {
  const std::string format = map.text("format");
  if (format != kFormat) {
    map.fail("format", "is '" + format + "', expected '" + std::string(kFormat) + "'");
  }
  const std::string mount = map.text("mount");
  const auto m = parseMount(mount);
  if (!m) map.fail("mount", "is '" + mount + "', expected eye_to_hand or eye_in_hand");
  map.allowOnly({"format", "mount", "created", "pickcell_version", "host", "dataset_hash",
                 cameraKey(*m), targetKey(*m), "camera", "intrinsics_mode", "rms_px", "counts",
                 "robot_sigma", "uncertainty", "solver", "dataset", "samples"});
  return *m;
}

// The optional summary groups: counts, robot_sigma, uncertainty, solver.
void readSummary(const MapReader& map, CalibrationRecord& r) {
  if (map.has("counts")) {
    const MapReader c = map.map("counts");
    c.allowOnly({"total", "detected", "used", "outliers"});
    r.total = count(c, "total");
    r.detected = count(c, "detected");
    r.used = count(c, "used");
    r.outliers = count(c, "outliers");
  }
  if (map.has("robot_sigma")) {
    const MapReader s = map.map("robot_sigma");
    s.allowOnly({"mm", "deg"});
    r.robot_sigma_mm = nonNegative(s, "mm");
    r.robot_sigma_deg = nonNegative(s, "deg");
  }
  if (map.has("uncertainty")) {
    const MapReader u = map.map("uncertainty");
    u.allowOnly({"camera_mm", "camera_deg", "camera_axes_mm", "camera_axes_deg"});
    r.camera_sigma_mm = nonNegative(u, "camera_mm");
    r.camera_sigma_deg = nonNegative(u, "camera_deg");
    r.camera_axis_sigma = readAxisSigmas(u);
  }
  if (map.has("solver")) {
    const MapReader s = map.map("solver");
    s.allowOnly({"seconds", "iterations"});
    r.solve_seconds = nonNegative(s, "seconds");
    r.iterations = count(s, "iterations");
  }
}

SampleStatus readStatus(const MapReader& s) {
  const std::string status = s.text("status");
  if (status == "used") return SampleStatus::kUsed;
  if (status == "outlier") return SampleStatus::kOutlier;
  if (status != "rejected") {
    s.fail("status", "is '" + status + "', expected used, outlier or rejected");
  }
  return SampleStatus::kRejected;
}

SampleRecord readSample(const MapReader& s) {
  s.allowOnly({"image", "status", "reason", "rms_px", "max_px", "correction_mm", "correction_deg",
               "error_sigma"});
  SampleRecord rec;
  rec.image = s.text("image");
  rec.status = readStatus(s);
  rec.reason = s.optionalText("reason").value_or("");
  for (auto [key, field] : {std::pair{"rms_px", &rec.rms_px},
                            {"max_px", &rec.max_px},
                            {"correction_mm", &rec.correction_mm},
                            {"correction_deg", &rec.correction_deg},
                            {"error_sigma", &rec.error_sigma}}) {
    if (s.has(key)) *field = nonNegative(s, key);
  }
  return rec;
}

std::vector<SampleRecord> readSamples(const MapReader& map) {
  std::vector<SampleRecord> samples;
  if (!map.has("samples")) return samples;
  const YAML::Node list = map.get("samples");
  if (!list.IsSequence()) map.fail("samples", "expected a list of samples");
  for (std::size_t i = 0; i < list.size(); ++i) {
    samples.push_back(
        readSample(MapReader(list[i], map.file(), "samples[" + std::to_string(i) + "]")));
  }
  return samples;
}

}  // namespace

std::string_view sampleStatusName(SampleStatus status) {
  switch (status) {
    case SampleStatus::kUsed:
      return "used";
    case SampleStatus::kOutlier:
      return "outlier";
    case SampleStatus::kRejected:
      return "rejected";
  }
  return "unknown";
}

std::string_view cameraKey(Mount mount) {
  return mount == Mount::kEyeInHand ? "flange_T_camera" : "base_T_camera";
}

std::string_view targetKey(Mount mount) {
  return mount == Mount::kEyeInHand ? "base_T_target" : "flange_T_target";
}

std::string_view pickcellVersion() {
  return PICKCELL_VERSION;
}

std::string datasetHash(const Dataset& dataset) {
  std::string text;
  for (const DatasetEntry& entry : dataset.entries) {
    std::string bytes;
    try {
      bytes = vision::readImageFile(entry.image);
    } catch (const InputError& e) {
      throw InputError(dataset.poses_file, entry.line, "", entry.image_text + ": " + e.what());
    }
    text += entry.image_text + "\n" + hexText(fnv1a64(bytes)) + " " +
            std::to_string(bytes.size()) + "\n";
    for (int i = 0; i < 16; ++i) {
      char number[32];
      std::snprintf(number, sizeof number, "%.17g ", entry.base_T_flange.matrix()(i / 4, i % 4));
      text += number;
    }
    text += "\n";
  }
  return "fnv1a64:" + hexText(fnv1a64(text));
}

Provenance provenanceNow(const Dataset& dataset) {
  return {utcNow(), std::string(pickcellVersion()), hostName(), datasetHash(dataset)};
}

std::string provenanceText(const Provenance& p) {
  if (p.created.empty() && p.pickcell_version.empty() && p.host.empty() &&
      p.dataset_hash.empty()) {
    return "created: unknown (the file predates the created, pickcell_version, host and "
           "dataset_hash keys)";
  }
  const auto known = [](const std::string& value) { return value.empty() ? "unknown" : value; };
  return "created " + known(p.created) + " by pickcell " + known(p.pickcell_version) + " on " +
         (p.host.empty() ? std::string("an unknown host") : p.host) + ", dataset " +
         known(p.dataset_hash);
}

io::Document calibrationFileDocument(const CalibrationRecord& record) {
  const io::Document plain = report::calibrationDocument(record);
  io::Document doc = io::Document::object();
  for (const auto& [key, value] : plain.items()) {
    doc[key] = value;
    if (key != "mount") continue;
    for (const auto& [name, field] : kProvenanceKeys) {
      if (!(record.provenance.*field).empty()) doc[name] = record.provenance.*field;
    }
  }
  return doc;
}

void writeCalibrationFile(const fs::path& path, const CalibrationRecord& record) {
  std::string text =
      "# pickcell calibration file. Transforms a_T_b: pose of frame b in frame a, mm and deg;\n"
      "# 'matrix' is authoritative (row-major 4x4), xyz_mm_rpy_deg is R = Rz(yaw) Ry(pitch) "
      "Rx(roll).\n";
  text += io::yaml_write::toYaml(calibrationFileDocument(record), kCalibrationBlockLevels);
  io::writeFileAtomically(path, text);
}

CalibrationRecord readCalibrationFile(const fs::path& path) {
  const std::string file = path.string();
  const YAML::Node root =
      io::yaml_read::loadFile(file, "a calibration file written by pickcell calibrate");
  const MapReader map(root, file, "");
  CalibrationRecord r;
  r.mount = readFormatAndMount(map);
  r.robot_T_camera = readTransform(map, cameraKey(r.mount));
  r.robot_T_target = readTransform(map, targetKey(r.mount));
  r.camera = vision::parseCamera(map.get("camera"), file, "camera");
  if (auto mode = map.optionalText("intrinsics_mode")) {
    const auto parsed = parseIntrinsicsMode(*mode);
    if (!parsed) {
      map.fail("intrinsics_mode", "is '" + *mode + "', expected fixed, refine or estimate");
    }
    r.intrinsics_mode = *parsed;
  }
  if (map.has("rms_px")) r.rms_px = nonNegative(map, "rms_px");
  readSummary(map, r);
  r.dataset = map.optionalText("dataset").value_or("");
  r.provenance = readProvenance(map);
  r.samples = readSamples(map);
  return r;
}

}  // namespace pickcell::calibration
