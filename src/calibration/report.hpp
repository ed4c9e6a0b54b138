// Reports: one document tree written either as YAML (the calibration file) or as JSON (--json),
// so both carry the same content, plus the human-readable tables of the command-line tool. The
// writers are in io/json_write and io/yaml_write.
#pragma once

#include <string>

#include "calibration/calibration_file.hpp"
#include "calibration/verify.hpp"
#include "geometry/transform.hpp"
#include "io/json_write.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration::report {

using io::Document;
/// JSON text (2-space indented, lists of numbers on one line), UTF-8; see io::json_write.
using io::json_write::toJson;
/// The shortest text that reads back as exactly `value` ("null" if not finite).
using io::json_write::numberText;

/// {matrix: [16 numbers row-major, mm], xyz_mm_rpy_deg: {x, y, z, roll, pitch, yaw}}.
Document transformValue(const geometry::Transform& a_T_b);
/// The keys of camera.yaml.
Document cameraValue(const vision::CameraIntrinsics& camera);
/// {x, y, z, roll, pitch, yaw, position_mm, rotation_deg}.
Document poseErrorValue(const PoseError& error);

/// The calibration file / `calibrate --json` document.
Document calibrationDocument(const CalibrationRecord& record);
/// The calibration document as the calibration file's YAML (without the comment lines on top):
/// top-level keys and their values as blocks, anything deeper on one line.
std::string calibrationYaml(const CalibrationRecord& record);
/// The `verify --json` document: {mode, calibration?, samples, skipped, count, max_abs, rms}.
Document verifyDocument(const VerifyReport& report);

/// Terminal summaries.
std::string calibrationSummary(const CalibrationRecord& record);
std::string verifyTable(const VerifyReport& report);

}  // namespace pickcell::calibration::report
