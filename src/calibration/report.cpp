#include "calibration/report.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <string_view>

#include "calibration/dataset.hpp"
#include "geometry/pose_convention.hpp"

namespace pickcell::calibration::report {
namespace {

// Length in bytes of the valid UTF-8 sequence at s[i], 0 if invalid.
std::size_t utf8Length(std::string_view s, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(i);
  std::size_t n = 0;
  unsigned min = 0;
  unsigned code = 0;
  if (c < 0x80) return 1;
  if ((c & 0xE0) == 0xC0) {
    n = 2, min = 0x80, code = c & 0x1Fu;
  } else if ((c & 0xF0) == 0xE0) {
    n = 3, min = 0x800, code = c & 0x0Fu;
  } else if ((c & 0xF8) == 0xF0) {
    n = 4, min = 0x10000, code = c & 0x07u;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    code = (code << 6) | (byte(i + k) & 0x3Fu);
  }
  if (code < min || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return n;
}

void indentTo(std::string& out, int indent) {
  out.append(static_cast<std::size_t>(indent), ' ');
}

bool isContainer(const Value& v) {
  return v.kind() == Value::Kind::kList || v.kind() == Value::Kind::kMap;
}

std::string scalarText(const Value& v) {
  switch (v.kind()) {
    case Value::Kind::kNull:
      return "null";
    case Value::Kind::kBool:
      return v.asBool() ? "true" : "false";
    case Value::Kind::kNumber:
      return std::isfinite(v.asNumber()) ? numberText(v.asNumber()) : "null";
    case Value::Kind::kInteger:
      return std::to_string(v.asInteger());
    case Value::Kind::kText:
      return quoted(v.asText());
    default:
      return "";
  }
}

void writeJson(const Value& v, int indent, std::string& out) {
  if (v.kind() == Value::Kind::kList) {
    if (v.items().empty()) {
      out += "[]";
      return;
    }
    // Lists of scalars stay on one line: matrices read better that way.
    bool scalars = true;
    for (const auto& item : v.items()) scalars = scalars && !isContainer(item);
    out += "[";
    for (std::size_t i = 0; i < v.items().size(); ++i) {
      if (i > 0) out += ",";
      if (scalars) {
        if (i > 0) out += " ";
      } else {
        out += "\n";
        indentTo(out, indent + 2);
      }
      writeJson(v.items()[i], indent + 2, out);
    }
    if (!scalars) {
      out += "\n";
      indentTo(out, indent);
    }
    out += "]";
    return;
  }
  if (v.kind() == Value::Kind::kMap) {
    if (v.entries().empty()) {
      out += "{}";
      return;
    }
    out += "{";
    for (std::size_t i = 0; i < v.entries().size(); ++i) {
      out += i > 0 ? ",\n" : "\n";
      indentTo(out, indent + 2);
      out += quoted(v.entries()[i].first) + ": ";
      writeJson(v.entries()[i].second, indent + 2, out);
    }
    out += "\n";
    indentTo(out, indent);
    out += "}";
    return;
  }
  out += scalarText(v);
}

// One-line YAML flow form: {key: value, ...} / [a, b].
void writeFlow(const Value& v, std::string& out) {
  if (v.kind() == Value::Kind::kList) {
    out += "[";
    for (std::size_t i = 0; i < v.items().size(); ++i) {
      if (i > 0) out += ", ";
      writeFlow(v.items()[i], out);
    }
    out += "]";
  } else if (v.kind() == Value::Kind::kMap) {
    out += "{";
    for (std::size_t i = 0; i < v.entries().size(); ++i) {
      if (i > 0) out += ", ";
      out += v.entries()[i].first + ": ";
      writeFlow(v.entries()[i].second, out);
    }
    out += "}";
  } else {
    out += scalarText(v);
  }
}

bool inlineInYaml(const Value& v) {
  if (!isContainer(v)) return true;
  if (v.flow()) return true;
  if (v.kind() == Value::Kind::kList) {
    if (v.items().empty()) return true;
    for (const auto& item : v.items()) {
      if (isContainer(item)) return false;
    }
    return true;  // a list of scalars
  }
  return v.entries().empty();
}

void writeYamlBlock(const Value& v, int indent, std::string& out);

void writeYamlMap(const Value& v, int indent, std::string& out, bool first_line_indented) {
  bool first = true;
  for (const auto& [key, child] : v.entries()) {
    if (!first || first_line_indented) indentTo(out, indent);
    first = false;
    out += key + ":";
    if (inlineInYaml(child)) {
      out += " ";
      writeFlow(child, out);
      out += "\n";
    } else {
      out += "\n";
      writeYamlBlock(child, indent + 2, out);
    }
  }
}

void writeYamlBlock(const Value& v, int indent, std::string& out) {
  if (v.kind() == Value::Kind::kMap) {
    writeYamlMap(v, indent, out, true);
    return;
  }
  for (const auto& item : v.items()) {
    indentTo(out, indent);
    out += "- ";
    if (inlineInYaml(item)) {
      writeFlow(item, out);
      out += "\n";
    } else if (item.kind() == Value::Kind::kMap) {
      writeYamlMap(item, indent + 2, out, false);
    } else {
      out += "\n";
      writeYamlBlock(item, indent + 2, out);
    }
  }
}

Value xyzRpyValue(const geometry::Transform& a_T_b) {
  const geometry::XyzRpy p = geometry::toXyzMmRpyDeg(a_T_b);
  Value v = Value::map(true);
  v.add("x", Value::number(p.x_mm)).add("y", Value::number(p.y_mm)).add("z", Value::number(p.z_mm));
  v.add("roll", Value::number(p.roll_deg))
      .add("pitch", Value::number(p.pitch_deg))
      .add("yaw", Value::number(p.yaw_deg));
  return v;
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

}  // namespace

Value Value::boolean(bool b) {
  Value v;
  v.kind_ = Kind::kBool;
  v.bool_ = b;
  return v;
}
Value Value::number(double d) {
  Value v;
  v.kind_ = Kind::kNumber;
  v.number_ = d;
  return v;
}
Value Value::integer(long long i) {
  Value v;
  v.kind_ = Kind::kInteger;
  v.integer_ = i;
  return v;
}
Value Value::text(std::string s) {
  Value v;
  v.kind_ = Kind::kText;
  v.text_ = std::move(s);
  return v;
}
Value Value::list(bool flow) {
  Value v;
  v.kind_ = Kind::kList;
  v.flow_ = flow;
  return v;
}
Value Value::map(bool flow) {
  Value v;
  v.kind_ = Kind::kMap;
  v.flow_ = flow;
  return v;
}
Value& Value::add(std::string key, Value value) {
  entries_.emplace_back(std::move(key), std::move(value));
  return *this;
}
Value& Value::push(Value value) {
  items_.push_back(std::move(value));
  return *this;
}

std::string quoted(const std::string& text) {
  std::string out = "\"";
  std::size_t i = 0;
  while (i < text.size()) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8Length(text, i);
    if (n == 0) {
      out += "\\ufffd";
      ++i;
      continue;
    }
    if (n > 1) {
      out.append(text, i, n);
      i += n;
      continue;
    }
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (c < 0x20 || c == 0x7F) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
          out += buffer;
        } else {
          out += static_cast<char>(c);
        }
    }
    ++i;
  }
  return out + "\"";
}

std::string numberText(double value) {
  if (!std::isfinite(value)) return "null";
  if (value == 0) return "0";  // also turns -0 into 0
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  std::string s(buffer, result.ptr);
  // JSON has no "1e+20" problem, but it needs a digit before an exponent: to_chars gives that.
  return s;
}

std::string toJson(const Value& value) {
  std::string out;
  writeJson(value, 0, out);
  return out + "\n";
}

std::string toYaml(const Value& value) {
  std::string out;
  if (inlineInYaml(value)) {
    writeFlow(value, out);
    return out + "\n";
  }
  writeYamlBlock(value, 0, out);
  return out;
}

Value transformValue(const geometry::Transform& a_T_b) {
  Value matrix = Value::list(true);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) matrix.push(Value::number(a_T_b.matrix()(r, c)));
  }
  Value v = Value::map();
  v.add("matrix", std::move(matrix));
  v.add("xyz_mm_rpy_deg", xyzRpyValue(a_T_b));
  return v;
}

Value cameraValue(const vision::CameraIntrinsics& camera) {
  Value v = Value::map();
  v.add("width", Value::integer(camera.width)).add("height", Value::integer(camera.height));
  v.add("fx", Value::number(camera.fx)).add("fy", Value::number(camera.fy));
  v.add("cx", Value::number(camera.cx)).add("cy", Value::number(camera.cy));
  Value d = Value::list(true);
  for (double k : camera.distortion) d.push(Value::number(k));
  v.add("distortion", std::move(d));
  v.add("calibrated", Value::boolean(camera.calibrated));
  return v;
}

Value poseErrorValue(const PoseError& e) {
  Value v = Value::map(true);
  v.add("x", Value::number(e.x_mm)).add("y", Value::number(e.y_mm)).add("z", Value::number(e.z_mm));
  v.add("roll", Value::number(e.roll_deg))
      .add("pitch", Value::number(e.pitch_deg))
      .add("yaw", Value::number(e.yaw_deg));
  v.add("position_mm", Value::number(e.position_mm));
  v.add("rotation_deg", Value::number(e.rotation_deg));
  return v;
}

Value calibrationDocument(const CalibrationRecord& r) {
  Value doc = Value::map();
  doc.add("format", Value::text("pickcell-calibration-1"));
  doc.add("mount", Value::text(std::string(mountName(r.mount))));
  doc.add(std::string(cameraKey(r.mount)), transformValue(r.robot_T_camera));
  doc.add(std::string(targetKey(r.mount)), transformValue(r.robot_T_target));
  doc.add("camera", cameraValue(r.camera));
  doc.add("intrinsics_mode", Value::text(std::string(intrinsicsModeName(r.intrinsics_mode))));
  doc.add("rms_px", Value::number(r.rms_px));
  Value counts = Value::map();
  counts.add("total", Value::integer(r.total))
      .add("detected", Value::integer(r.detected))
      .add("used", Value::integer(r.used))
      .add("outliers", Value::integer(r.outliers));
  doc.add("counts", std::move(counts));
  Value sigma = Value::map();
  sigma.add("mm", Value::number(r.robot_sigma_mm)).add("deg", Value::number(r.robot_sigma_deg));
  doc.add("robot_sigma", std::move(sigma));
  Value uncertainty = Value::map();
  uncertainty.add("camera_mm", Value::number(r.camera_sigma_mm))
      .add("camera_deg", Value::number(r.camera_sigma_deg));
  doc.add("uncertainty", std::move(uncertainty));
  Value solver = Value::map();
  solver.add("seconds", Value::number(r.solve_seconds))
      .add("iterations", Value::integer(r.iterations));
  doc.add("solver", std::move(solver));
  doc.add("dataset", Value::text(r.dataset));
  Value samples = Value::list();
  for (const auto& s : r.samples) {
    Value v = Value::map(true);
    v.add("image", Value::text(s.image));
    v.add("status", Value::text(std::string(sampleStatusName(s.status))));
    if (!s.reason.empty()) v.add("reason", Value::text(s.reason));
    if (s.status != SampleStatus::kRejected) {
      v.add("rms_px", Value::number(s.rms_px)).add("max_px", Value::number(s.max_px));
      v.add("correction_mm", Value::number(s.correction_mm))
          .add("correction_deg", Value::number(s.correction_deg))
          .add("error_sigma", Value::number(s.error_sigma));
    }
    samples.push(std::move(v));
  }
  doc.add("samples", std::move(samples));
  return doc;
}

Value verifyDocument(const VerifyReport& report) {
  Value doc = Value::map();
  doc.add("mode", Value::text(report.mode));
  if (!report.calibration.empty()) doc.add("calibration", Value::text(report.calibration));
  doc.add("mount", Value::text(std::string(mountName(report.mount))));
  Value samples = Value::list();
  Value skipped = Value::list();
  for (const auto& s : report.samples) {
    if (!s.ok) {
      Value v = Value::map(true);
      v.add("image", Value::text(s.image)).add("reason", Value::text(s.reason));
      skipped.push(std::move(v));
      continue;
    }
    Value v = Value::map();
    v.add("image", Value::text(s.image));
    const PoseError& e = s.error;
    v.add("x", Value::number(e.x_mm))
        .add("y", Value::number(e.y_mm))
        .add("z", Value::number(e.z_mm));
    v.add("roll", Value::number(e.roll_deg))
        .add("pitch", Value::number(e.pitch_deg))
        .add("yaw", Value::number(e.yaw_deg));
    v.add("position_mm", Value::number(e.position_mm));
    v.add("rotation_deg", Value::number(e.rotation_deg));
    v.add("pnp_rms_px", Value::number(s.pnp_rms_px));
    v.add("recorded", xyzRpyValue(s.recorded));
    v.add("predicted", xyzRpyValue(s.predicted));
    samples.push(std::move(v));
  }
  doc.add("samples", std::move(samples));
  doc.add("skipped", std::move(skipped));
  doc.add("count", Value::integer(report.stats.count));
  doc.add("max_abs", poseErrorValue(report.stats.max_abs));
  doc.add("rms", poseErrorValue(report.stats.rms));
  return doc;
}

std::string calibrationSummary(const CalibrationRecord& r) {
  std::string out;
  out += "Calibration (" + std::string(mountName(r.mount)) + ", intrinsics " +
         std::string(intrinsicsModeName(r.intrinsics_mode)) + ")\n";
  out += "  samples          " + std::to_string(r.total) + " total, " + std::to_string(r.detected) +
         " detected, " + std::to_string(r.used) + " used, " + std::to_string(r.outliers) +
         " outliers\n";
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

  std::size_t name_width = 5;
  for (const auto& s : r.samples) name_width = std::max(name_width, s.image.size());
  out +=
      "\n  " + pad("image", name_width) + "  status    rms_px  max_px  corr_mm  corr_deg  sigma\n";
  for (const auto& s : r.samples) {
    out += "  " + pad(s.image, name_width) + "  " + pad(std::string(sampleStatusName(s.status)), 8);
    if (s.status == SampleStatus::kRejected) {
      out += "  " + s.reason + "\n";
      continue;
    }
    out += padLeft(fixed(s.rms_px, 3), 8) + padLeft(fixed(s.max_px, 3), 8) +
           padLeft(fixed(s.correction_mm, 3), 9) + padLeft(fixed(s.correction_deg, 4), 10) +
           padLeft(fixed(s.error_sigma, 2), 7);
    if (!s.reason.empty()) out += "  " + s.reason;
    out += "\n";
  }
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

  // The seed report's Table 1 layout, one row per quantity.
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
