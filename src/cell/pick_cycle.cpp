#include "cell/pick_cycle.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <set>
#include <utility>

#include "cell/locate.hpp"
#include "cell/pick_chain.hpp"
#include "io/errors.hpp"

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
  CycleOutcome out = answering(request);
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
  frames_.setFlangePose(std::nullopt);  // the frame is of the work piece
  if (Step stop = locateWork(*job, calibration.camera, out)) return stop;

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
    return Stop{ResultCode::kUnknownCommand,
                "command " + std::to_string(request.command) +
                    " is not known (1 locate_and_pick, 2 to 8 commissioning: pickcell registers "
                    "lists them)"};
  }
  job = findJob(request.job);
  if (job == nullptr) {
    return Stop{ResultCode::kUnknownJob,
                "job " + std::to_string(request.job) + " is not configured"};
  }
  if (!config_.calibration) return Stop{ResultCode::kCalibrationMissing, "no calibration loaded"};
  return std::nullopt;
}

// Grab, detection and PnP: camera_T_work and its reprojection RMS, within the limit.
PickCycle::Step PickCycle::locateWork(const Job& job, const vision::CameraIntrinsics& camera,
                                      CycleOutcome& out) {
  LocateSpec spec;
  spec.target = &job.target;
  spec.object_points = &objectPoints(job);
  spec.camera = &camera;
  spec.what = "job " + std::to_string(job.id) + " target";
  spec.camera_what = "the calibration";
  spec.grab_timeout = config_.grab_timeout;
  spec.max_rms_px = config_.max_reprojection_rms_px;
  Located located = grabAndLocate(frames_, spec);
  takeMeasurements(located, out);
  if (!located.ok()) return Stop{located.code, std::move(located.detail)};
  return std::nullopt;
}

CycleOutcome answering(const PlcRequest& request) {
  CycleOutcome out;
  out.result.response_id = request.request_id;
  out.result.generation = request.generation;
  out.result.command = request.command;
  out.result.job = request.job;
  return out;
}

void takeMeasurements(const Located& located, CycleOutcome& out) {
  out.grab_ms = located.grab_ms;
  out.detect_ms = located.detect_ms;
  out.pnp_ms = located.pnp_ms;
  out.result.reprojection_rms_px = located.rms_px;
  out.camera_T_work = located.camera_T_target;
  out.view = located.view;
}

const std::vector<Eigen::Vector3d>& PickCycle::objectPoints(const Job& job) const {
  return object_points_[static_cast<std::size_t>(&job - config_.jobs.data())];
}

std::string PickCycle::readyText() const {
  const auto jobs = config_.jobs.size();
  std::string text = std::to_string(jobs) + (jobs == 1 ? " job" : " jobs");
  const std::string camera = cameraName();
  if (!camera.empty()) text += ", camera " + camera;
  if (const auto& c = config_.calibration; c && c->sigma_mm > 0) {
    char sigma[96];
    std::snprintf(sigma, sizeof sigma, ", calibration 1 sigma %.3f mm %.4f deg", c->sigma_mm,
                  c->sigma_deg);
    text += sigma;
  }
  return text;
}

void PickCycle::setCalibration(std::optional<CellCalibration> calibration) {
  if (calibration) validateCalibration(*calibration, frames_, calibration->file);
  config_.calibration = std::move(calibration);
}

void PickCycle::reconfigure(PickCycleConfig config) {
  validateConfig(config, frames_);
  std::vector<std::vector<Eigen::Vector3d>> object_points;
  object_points.reserve(config.jobs.size());
  for (const Job& job : config.jobs) object_points.push_back(vision::objectPoints(job.target));
  config_ = std::move(config);
  object_points_ = std::move(object_points);
}

bool PickCycle::setGrasp(std::uint16_t job_id, const geometry::Transform& work_T_flange) {
  if (!isRigid(work_T_flange)) return false;
  const auto it = std::find_if(config_.jobs.begin(), config_.jobs.end(),
                               [job_id](const Job& job) { return job.id == job_id; });
  if (it == config_.jobs.end()) return false;
  it->work_T_flange = work_T_flange;
  return true;
}

}  // namespace pickcell::cell
