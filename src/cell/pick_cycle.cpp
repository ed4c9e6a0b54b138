#include "cell/pick_cycle.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <set>
#include <utility>

#include "io/errors.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace pickcell::cell {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string jobKey(std::size_t index, const char* field) {
  return "jobs[" + std::to_string(index) + "]." + field;
}

bool isRigid(const geometry::Transform& t) {
  const geometry::Matrix4& m = t.matrix();
  if (!m.allFinite()) return false;
  const geometry::Matrix3 r = t.linear();
  return (r.transpose() * r - geometry::Matrix3::Identity()).norm() < 1e-6 && r.determinant() > 0 &&
         m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

std::string vec3Text(const Eigen::Vector3d& v) {
  char text[96];
  std::snprintf(text, sizeof text, "(%.1f, %.1f, %.1f)", v.x(), v.y(), v.z());
  return text;
}

std::string num(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

void validateTarget(const vision::TargetSpec& target, const std::string& key,
                    const std::string& file) {
  if (target.type == vision::TargetType::kAprilTag) {
    if (target.tags.empty()) throw InputError(file, 0, key, "an apriltag target needs >= 1 tag");
    for (const auto& tag : target.tags) {
      if (!(tag.size_mm > 0)) throw InputError(file, 0, key, "tag sizes must be > 0 mm");
    }
    return;
  }
  if (target.rows < 2 || target.cols < 2) {
    throw InputError(file, 0, key,
                     "rows and cols must be >= 2 (got " + std::to_string(target.rows) + " x " +
                         std::to_string(target.cols) + ")");
  }
  if (!(target.spacing_mm > 0)) throw InputError(file, 0, key, "spacing_mm must be > 0");
  const bool circles = target.type == vision::TargetType::kCirclesAsymmetric ||
                       target.type == vision::TargetType::kCirclesSymmetric;
  if (circles && !(target.diameter_mm > 0 && target.diameter_mm < 2 * target.spacing_mm)) {
    throw InputError(file, 0, key, "diameter_mm must be > 0 and below the circle pitch");
  }
}

void validateConfig(const PickCycleConfig& config, const FrameSource& frames) {
  const std::string& file = config.source;
  if (config.jobs.empty()) throw InputError(file, 0, "jobs", "at least one job is expected");
  std::set<std::uint16_t> ids;
  for (std::size_t i = 0; i < config.jobs.size(); ++i) {
    const Job& job = config.jobs[i];
    if (!ids.insert(job.id).second) {
      throw InputError(file, 0, jobKey(i, "id"),
                       "job id " + std::to_string(job.id) + " is used twice; ids must be unique");
    }
    validateTarget(job.target, jobKey(i, "target"), file);
    if (!isRigid(job.work_T_flange)) {
      throw InputError(file, 0, jobKey(i, "work_T_flange"), "expected a rigid transform");
    }
  }
  const Workspace& ws = config.workspace;
  if (!ws.min_mm.allFinite()) throw InputError(file, 0, "workspace.min_mm", "expected numbers");
  if (!ws.max_mm.allFinite()) throw InputError(file, 0, "workspace.max_mm", "expected numbers");
  for (int axis = 0; axis < 3; ++axis) {
    if (!(ws.min_mm[axis] < ws.max_mm[axis])) {
      throw InputError(file, 0, "workspace.max_mm",
                       "expected max > min on every axis (min " + vec3Text(ws.min_mm) + ", max " +
                           vec3Text(ws.max_mm) + ")");
    }
  }
  if (!(ws.max_tilt_deg >= 0 && ws.max_tilt_deg <= 180)) {
    throw InputError(file, 0, "workspace.max_tilt_deg", "expected 0 .. 180 degrees");
  }
  if (!ws.tool_down.allFinite() || !(ws.tool_down.norm() > 1e-9)) {
    throw InputError(file, 0, "workspace.tool_down", "expected a non-zero direction");
  }
  if (config.grab_timeout.count() <= 0) {
    throw InputError(file, 0, "grab_timeout_ms", "expected > 0 ms");
  }
  if (!(config.max_reprojection_rms_px > 0)) {
    throw InputError(file, 0, "max_reprojection_rms_px", "expected > 0 px");
  }
  if (config.calibration) {
    const vision::CameraIntrinsics& camera = config.calibration->camera;
    if (camera.width <= 0 || camera.height <= 0 || !(camera.fx > 0) || !(camera.fy > 0)) {
      throw InputError(file, 0, "calibration.camera",
                       "expected a positive image size and focal lengths");
    }
    // A calibration for another image size belongs to another camera or mode: refuse to start
    // rather than answer every request with a wrong setpoint.
    if (frames.width() > 0 && frames.height() > 0 &&
        (frames.width() != camera.width || frames.height() != camera.height)) {
      throw InputError(file, 0, "calibration.camera",
                       "the calibration is for " + std::to_string(camera.width) + "x" +
                           std::to_string(camera.height) + " images but the camera delivers " +
                           std::to_string(frames.width()) + "x" + std::to_string(frames.height()));
    }
    if (!isRigid(config.calibration->base_T_camera)) {
      throw InputError(file, 0, "calibration.base_T_camera", "expected a rigid transform");
    }
  }
}

std::string frameStatusText(Frame::Status status) {
  switch (status) {
    case Frame::Status::kOk:
      return "ok";
    case Frame::Status::kTimeout:
      return "timeout";
    case Frame::Status::kDisconnected:
      return "disconnected";
    case Frame::Status::kError:
      return "error";
  }
  return "error";
}

// Why a grabbed frame cannot be used, or "" when it can.
std::string frameProblem(const Frame& frame) {
  if (frame.status != Frame::Status::kOk) {
    return "grab " + frameStatusText(frame.status) +
           (frame.message.empty() ? std::string() : ": " + frame.message);
  }
  if (frame.image.empty()) return "grab returned an empty image";
  if (frame.image.type() != CV_8UC1) return "grab returned an image that is not 8-bit grey";
  return {};
}

}  // namespace

PickCycle::PickCycle(PickCycleConfig config, FrameSource& frames)
    : config_(std::move(config)), frames_(frames) {
  validateConfig(config_, frames_);
  config_.workspace.tool_down.normalize();
  object_points_.reserve(config_.jobs.size());
  for (const Job& job : config_.jobs) object_points_.push_back(vision::objectPoints(job.target));
}

const Job* PickCycle::findJob(std::uint16_t id) const {
  const auto it = std::find_if(config_.jobs.begin(), config_.jobs.end(),
                               [id](const Job& job) { return job.id == id; });
  return it == config_.jobs.end() ? nullptr : &*it;
}

bool PickCycle::probeCamera(std::chrono::milliseconds timeout, std::string* message) {
  const std::string problem = frameProblem(frames_.grab(timeout));
  if (message != nullptr) *message = problem;
  return problem.empty();
}

CycleOutcome PickCycle::run(const PlcRequest& request) {
  const auto start = Clock::now();
  CycleOutcome out;
  out.result.response_id = request.request_id;
  out.result.generation = request.generation;
  out.result.command = request.command;
  out.result.job = request.job;
  auto finish = [&](ResultCode code, std::string detail) -> CycleOutcome {
    out.result.code = code;
    out.detail = std::move(detail);
    if (code != ResultCode::kSuccess) out.result.base_T_flange = geometry::Transform::Identity();
    out.result.cycle_time_ms = static_cast<std::uint32_t>(std::lround(msSince(start)));
    return out;
  };

  try {
    if (request.command != static_cast<std::uint16_t>(Command::kLocateAndPick)) {
      return finish(ResultCode::kUnknownCommand, "command " + std::to_string(request.command) +
                                                     " is not known (1 = " + "locate-and-pick)");
    }
    const Job* job = findJob(request.job);
    if (job == nullptr) {
      return finish(ResultCode::kUnknownJob,
                    "job " + std::to_string(request.job) + " is not configured");
    }
    const std::size_t job_index = static_cast<std::size_t>(job - config_.jobs.data());
    if (!config_.calibration) {
      return finish(ResultCode::kCalibrationMissing, "no calibration loaded");
    }
    const CellCalibration& calibration = *config_.calibration;

    const auto grab_start = Clock::now();
    const Frame frame = frames_.grab(config_.grab_timeout);
    out.grab_ms = msSince(grab_start);
    if (const std::string problem = frameProblem(frame); !problem.empty()) {
      return finish(frame.status == Frame::Status::kOk && !frame.image.empty()
                        ? ResultCode::kInternalError
                        : ResultCode::kCameraFault,
                    problem);
    }
    if (frame.image.cols != calibration.camera.width ||
        frame.image.rows != calibration.camera.height) {
      return finish(ResultCode::kCalibrationMissing,
                    "frame is " + std::to_string(frame.image.cols) + "x" +
                        std::to_string(frame.image.rows) + " but the calibration is for " +
                        std::to_string(calibration.camera.width) + "x" +
                        std::to_string(calibration.camera.height));
    }

    const auto detect_start = Clock::now();
    const vision::Detection detection = vision::detectTarget(frame.image, job->target);
    out.detect_ms = msSince(detect_start);
    if (!detection.found) {
      return finish(ResultCode::kTargetNotFound,
                    "job " + std::to_string(job->id) + " target not found: " + detection.failure);
    }

    const auto pnp_start = Clock::now();
    const vision::PnpResult pnp =
        vision::estimatePose(calibration.camera, object_points_[job_index], detection);
    out.pnp_ms = msSince(pnp_start);
    if (!pnp.ok)
      return finish(ResultCode::kPoorDetection, "pose estimation failed: " + pnp.failure);
    out.result.reprojection_rms_px = pnp.rms_px;
    out.camera_T_work = pnp.camera_T_target;
    if (!(pnp.rms_px <= config_.max_reprojection_rms_px)) {
      return finish(ResultCode::kPoorDetection,
                    "reprojection RMS " + num(pnp.rms_px, 3) + " px exceeds the limit " +
                        num(config_.max_reprojection_rms_px, 3) + " px");
    }

    // The seed's eq. (3): G_RH = G_RC G_CW G_WH.
    const geometry::Transform& base_T_camera = calibration.base_T_camera;
    const geometry::Transform& camera_T_work = pnp.camera_T_target;
    const geometry::Transform& work_T_flange = job->work_T_flange;
    const geometry::Transform base_T_flange = base_T_camera * camera_T_work * work_T_flange;

    const Workspace& ws = config_.workspace;
    const Eigen::Vector3d origin = base_T_flange.translation();
    if ((origin.array() < ws.min_mm.array()).any() || (origin.array() > ws.max_mm.array()).any()) {
      return finish(ResultCode::kOutsideWorkspace,
                    "flange origin " + vec3Text(origin) + " mm is outside the box " +
                        vec3Text(ws.min_mm) + " .. " + vec3Text(ws.max_mm));
    }
    const Eigen::Vector3d flange_z = base_T_flange.linear().col(2);
    const double cos_tilt = std::clamp(flange_z.dot(ws.tool_down), -1.0, 1.0);
    const double tilt_deg = geometry::radToDeg(std::acos(cos_tilt));
    if (tilt_deg > ws.max_tilt_deg) {
      return finish(ResultCode::kTiltLimit, "flange z axis is " + num(tilt_deg, 1) +
                                                " deg from tool_down, limit " +
                                                num(ws.max_tilt_deg, 1) + " deg");
    }
    out.result.base_T_flange = base_T_flange;
    return finish(ResultCode::kSuccess, {});
  } catch (const std::exception& e) {
    return finish(ResultCode::kInternalError, std::string("unexpected exception: ") + e.what());
  }
}

}  // namespace pickcell::cell
