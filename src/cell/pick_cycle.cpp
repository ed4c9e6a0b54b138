#include "cell/pick_cycle.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <set>
#include <utility>

#include "cell/pick_chain.hpp"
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

void validateJobs(const PickCycleConfig& config) {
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
}

void validateCalibration(const CellCalibration& calibration, const FrameSource& frames,
                         const std::string& file) {
  const vision::CameraIntrinsics& camera = calibration.camera;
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
  if (!isRigid(calibration.base_T_camera)) {
    throw InputError(file, 0, "calibration.base_T_camera", "expected a rigid transform");
  }
}

void validateConfig(const PickCycleConfig& config, const FrameSource& frames) {
  const std::string& file = config.source;
  validateJobs(config);
  validate(config.workspace, file);
  if (config.grab_timeout.count() <= 0) {
    throw InputError(file, 0, "cycle.grab_timeout_ms", "expected > 0 ms");
  }
  if (!(config.max_reprojection_rms_px > 0)) {
    throw InputError(file, 0, "cycle.max_reprojection_rms_px", "expected > 0 px");
  }
  if (config.calibration) validateCalibration(*config.calibration, frames, file);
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
  Step stop;
  try {
    stop = runSteps(request, out);
  } catch (const std::exception& e) {
    stop = Stop{ResultCode::kInternalError, std::string("unexpected exception: ") + e.what()};
  }
  out.result.code = stop ? stop->code : ResultCode::kSuccess;
  if (stop) {
    out.detail = std::move(stop->detail);
    out.result.base_T_flange = geometry::Transform::Identity();
  }
  out.result.cycle_time_ms = static_cast<std::uint32_t>(std::lround(msSince(start)));
  return out;
}

PickCycle::Step PickCycle::runSteps(const PlcRequest& request, CycleOutcome& out) {
  const Job* job = nullptr;
  if (Step stop = checkRequest(request, job)) return stop;
  const CellCalibration& calibration = *config_.calibration;
  cv::Mat image;
  if (Step stop = grabFrame(calibration.camera, out, image)) return stop;
  if (Step stop = locateWork(*job, calibration.camera, image, out)) return stop;

  // The research report's eq. (3): G_RH = G_RC G_CW G_WH.
  const geometry::Transform base_T_flange =
      flangeTarget(calibration.base_T_camera, out.camera_T_work, job->work_T_flange);
  if (auto problem = checkSetpoint(config_.workspace, base_T_flange)) {
    return Stop{problem->code, std::move(problem->detail)};
  }
  out.result.base_T_flange = base_T_flange;
  return std::nullopt;
}

// Command, job, then calibration: answered without touching the camera.
PickCycle::Step PickCycle::checkRequest(const PlcRequest& request, const Job*& job) const {
  if (request.command != static_cast<std::uint16_t>(Command::kLocateAndPick)) {
    return Stop{ResultCode::kUnknownCommand, "command " + std::to_string(request.command) +
                                                 " is not known (1 = " + "locate-and-pick)"};
  }
  job = findJob(request.job);
  if (job == nullptr) {
    return Stop{ResultCode::kUnknownJob,
                "job " + std::to_string(request.job) + " is not configured"};
  }
  if (!config_.calibration) return Stop{ResultCode::kCalibrationMissing, "no calibration loaded"};
  return std::nullopt;
}

// One grab; the frame must be usable and of the calibration's size.
PickCycle::Step PickCycle::grabFrame(const vision::CameraIntrinsics& camera, CycleOutcome& out,
                                     cv::Mat& image) {
  const auto grab_start = Clock::now();
  const Frame frame = frames_.grab(config_.grab_timeout);
  out.grab_ms = msSince(grab_start);
  if (std::string problem = frameProblem(frame); !problem.empty()) {
    const bool driver_failed = frame.status != Frame::Status::kOk || frame.image.empty();
    return Stop{driver_failed ? ResultCode::kCameraFault : ResultCode::kInternalError,
                std::move(problem)};
  }
  if (frame.image.cols != camera.width || frame.image.rows != camera.height) {
    return Stop{ResultCode::kCalibrationMissing,
                "frame is " + std::to_string(frame.image.cols) + "x" +
                    std::to_string(frame.image.rows) + " but the calibration is for " +
                    std::to_string(camera.width) + "x" + std::to_string(camera.height)};
  }
  image = frame.image;
  return std::nullopt;
}

// Detection and PnP: camera_T_work and its reprojection RMS, which must be within the limit.
PickCycle::Step PickCycle::locateWork(const Job& job, const vision::CameraIntrinsics& camera,
                                      const cv::Mat& image, CycleOutcome& out) const {
  const auto detect_start = Clock::now();
  const vision::Detection detection = vision::detectTarget(image, job.target);
  out.detect_ms = msSince(detect_start);
  if (!detection.found) {
    return Stop{ResultCode::kTargetNotFound,
                "job " + std::to_string(job.id) + " target not found: " + detection.failure};
  }
  const std::size_t job_index = static_cast<std::size_t>(&job - config_.jobs.data());
  const auto pnp_start = Clock::now();
  const vision::PnpResult pnp = vision::estimatePose(camera, object_points_[job_index], detection);
  out.pnp_ms = msSince(pnp_start);
  if (!pnp.ok) return Stop{ResultCode::kPoorDetection, "pose estimation failed: " + pnp.failure};
  out.result.reprojection_rms_px = pnp.rms_px;
  out.camera_T_work = pnp.camera_T_target;
  if (!(pnp.rms_px <= config_.max_reprojection_rms_px)) {
    return Stop{ResultCode::kPoorDetection, "reprojection RMS " + num(pnp.rms_px, 3) +
                                                " px exceeds the limit " +
                                                num(config_.max_reprojection_rms_px, 3) + " px"};
  }
  return std::nullopt;
}

}  // namespace pickcell::cell
