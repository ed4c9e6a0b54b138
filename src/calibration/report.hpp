// Reports: one document tree written either as YAML (the calibration file) or as JSON (--json),
// so both carry the same content, plus the human-readable tables of the command-line tool.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "calibration/calibration_file.hpp"
#include "calibration/verify.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration::report {

/// A JSON-like value. Maps keep insertion order. Non-finite numbers are written as null.
class Value {
 public:
  enum class Kind { kNull, kBool, kNumber, kInteger, kText, kList, kMap };

  Value() = default;
  static Value boolean(bool b);
  static Value number(double d);
  static Value integer(long long i);
  static Value text(std::string s);
  /// `flow`: in YAML, write on one line ({a: 1} / [1, 2]) instead of as a block.
  static Value list(bool flow = false);
  static Value map(bool flow = false);

  /// Appends to a map (returns *this for chaining).
  Value& add(std::string key, Value value);
  /// Appends to a list.
  Value& push(Value value);

  Kind kind() const { return kind_; }
  bool flow() const { return flow_; }
  bool asBool() const { return bool_; }
  double asNumber() const { return number_; }
  long long asInteger() const { return integer_; }
  const std::string& asText() const { return text_; }
  const std::vector<Value>& items() const { return items_; }
  const std::vector<std::pair<std::string, Value>>& entries() const { return entries_; }

 private:
  Kind kind_ = Kind::kNull;
  bool flow_ = false;
  bool bool_ = false;
  double number_ = 0;
  long long integer_ = 0;
  std::string text_;
  std::vector<Value> items_;
  std::vector<std::pair<std::string, Value>> entries_;
};

/// JSON text (2-space indented), UTF-8; invalid UTF-8 bytes in texts become U+FFFD.
std::string toJson(const Value& value);
/// YAML text, block style except for flow values; texts double-quoted with JSON escapes.
std::string toYaml(const Value& value);

/// A string literal with JSON escapes and quotes (valid in JSON and as a YAML double-quoted
/// scalar).
std::string quoted(const std::string& text);
/// The shortest text that reads back as exactly `value`.
std::string numberText(double value);

/// {matrix: [16 numbers row-major, mm], xyz_mm_rpy_deg: {x, y, z, roll, pitch, yaw}}.
Value transformValue(const geometry::Transform& a_T_b);
/// The keys of camera.yaml.
Value cameraValue(const vision::CameraIntrinsics& camera);
/// {x, y, z, roll, pitch, yaw, position_mm, rotation_deg}.
Value poseErrorValue(const PoseError& error);

/// The calibration file / `calibrate --json` document.
Value calibrationDocument(const CalibrationRecord& record);
/// The `verify --json` document: {mode, calibration?, samples, skipped, count, max_abs, rms}.
Value verifyDocument(const VerifyReport& report);

/// Terminal summaries.
std::string calibrationSummary(const CalibrationRecord& record);
std::string verifyTable(const VerifyReport& report);

}  // namespace pickcell::calibration::report
