// Commissioning's commands that change or use the active calibration: accept, rollback,
// check_pose and teach_grasp (commissioning.hpp).
#include <cstdio>

#include "cell/commissioning.hpp"
#include "cell/locate.hpp"
#include "cell/solve_worker.hpp"
#include "cell/workspace.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"

namespace pickcell::cell {
namespace {

std::string fixed(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

std::string poseText(const geometry::Transform& pose) {
  const auto p = geometry::toXyzMmRpyDeg(pose);
  return "x=" + fixed(p.x_mm, 3) + " y=" + fixed(p.y_mm, 3) + " z=" + fixed(p.z_mm, 3) +
         " roll=" + fixed(p.roll_deg, 4) + " pitch=" + fixed(p.pitch_deg, 4) +
         " yaw=" + fixed(p.yaw_deg, 4);
}

// accept: the active report becomes the previous one and the solve's pending report the active
// one, as the calibration files move. Not fatal: the calibration is in service either way.
std::string promoteReport(const std::filesystem::path& state_directory) {
  const ReportDirectories dirs = reportDirectories(state_directory);
  try {
    io::removeTree(dirs.previous);
    io::exchangeDurably(dirs.active, dirs.previous);  // previous is absent: a rename
    io::exchangeDurably(dirs.pending, dirs.active);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

// rollback: the previous report and the active one change places (an absent one stays absent
// under the other name, so a calibration never shows another one's report).
std::string swapReports(const std::filesystem::path& state_directory) {
  const ReportDirectories dirs = reportDirectories(state_directory);
  try {
    io::exchangeDurably(dirs.previous, dirs.active);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

}  // namespace

// Puts `record` into the pick cycle; it must fit the camera (validated there).
Commissioning::Step Commissioning::activate(const calibration::CalibrationRecord& record,
                                            const std::string& file) {
  try {
    pick_.setCalibration(cellCalibration(record, file));
  } catch (const InputError& e) {
    return Stop{ResultCode::kCalibrationMissing, std::string("not usable: ") + e.what()};
  }
  return std::nullopt;
}

// accept (4) takes only an ok verdict; accept_override (9) any verdict. Neither reads `job`: a
// job left in the register from a pick must not decide what goes into service.
Commissioning::Step Commissioning::accept(bool override_verdict) {
  std::optional<calibration::CalibrationRecord> record;
  calibration::Verdict verdict = calibration::Verdict::kFailed;
  CalibrationSource source = CalibrationSource::kNone;
  {
    const std::lock_guard lock(mutex_);
    record = solved_;
    verdict = solved_verdict_;
    source = registers_.source;
  }
  if (!record) {
    return Stop{ResultCode::kNothingToAccept,
                "no solved calibration to accept (solve first; each result is accepted once, "
                "and a solve that found no solution has none)"};
  }
  if (verdict != calibration::Verdict::kOk && !override_verdict) {
    return Stop{ResultCode::kVerdictNotOk,
                "the verdict is " + std::string(calibration::verdictName(verdict)) +
                    "; send accept_override (9) to activate it anyway"};
  }
  const std::optional<CellCalibration> before = pick_.config().calibration;
  // The configuration's calibration in service is kept, so that rollback can return to it.
  std::optional<std::filesystem::path> configured;
  if (source == CalibrationSource::kConfiguration && before) configured = before->file;
  if (Step stop = activate(*record, store_.activeFile().string())) return stop;
  try {
    if (const std::string problem = store_.accept(*record, configured); !problem.empty()) {
      warning("accept: the configuration's calibration was not kept, rollback cannot return "
              "to it: " + problem);
    }
  } catch (const InputError& e) {
    pick_.setCalibration(before);  // the files say the old one is active: so does the cycle
    warning(std::string("accept: ") + e.what());
    return Stop{ResultCode::kStorageError, e.what()};
  }
  if (const std::string problem = promoteReport(store_.directory()); !problem.empty()) {
    warning("accept: the calibration report was not moved into place: " + problem);
  }
  const std::lock_guard lock(mutex_);
  solved_.reset();
  registers_.source = CalibrationSource::kStateDirectory;
  publishLocked();
  const bool overridden = override_verdict && verdict != calibration::Verdict::kOk;
  notice("accepted calibration" + std::string(overridden ? " (verdict overridden: " : " (") +
         std::string(calibration::verdictName(verdict)) + "), now active: " +
         store_.activeFile().string() + "; base_T_camera " + poseText(record->robot_T_camera));
  return std::nullopt;
}

Commissioning::Step Commissioning::rollback() {
  if (!store_.hasPrevious()) {
    return Stop{ResultCode::kNothingToAccept,
                "no calibration was active before the last accept: nothing to roll back to"};
  }
  calibration::CalibrationRecord record;
  const std::optional<CellCalibration> before = pick_.config().calibration;
  // A kept copy of the configuration's calibration: in service under the configuration's name.
  const std::optional<std::filesystem::path> configured =
      StateStore::keptConfiguration(store_.previousFile());
  try {
    record = calibration::readCalibrationFile(store_.previousFile());
    // Checked before the files swap; once swapped it is the active file.
    const std::string file = configured ? configured->string() : store_.activeFile().string();
    if (Step stop = activate(record, file)) return stop;
    store_.rollback();
  } catch (const InputError& e) {
    pick_.setCalibration(before);
    warning(std::string("rollback: ") + e.what());
    return Stop{ResultCode::kStorageError, e.what()};
  }
  if (const std::string problem = swapReports(store_.directory()); !problem.empty()) {
    warning("rollback: the calibration reports were not swapped: " + problem);
  }
  const std::lock_guard lock(mutex_);
  registers_.source =
      configured ? CalibrationSource::kConfiguration : CalibrationSource::kStateDirectory;
  publishLocked();
  notice("rolled back: the previous calibration is active again" +
         (configured ? " (the configuration's " + configured->string() + ")" : std::string()) +
         "; base_T_camera " + poseText(record.robot_T_camera));
  return std::nullopt;
}

// A check_pose that fails leaves no check to read: the registers must not show the last good one
// as if it were this answer.
Commissioning::Step Commissioning::check(const PlcRequest& request, CycleOutcome& out) {
  Step stop = measureCheck(request, out);
  if (stop) {
    const std::lock_guard lock(mutex_);
    registers_.check_error_mm = kNoCheckValue;
    registers_.check_error_deg = kNoCheckValue;
    registers_.drift_warning = false;
    publishLocked();
  }
  return stop;
}

Commissioning::Step Commissioning::measureCheck(const PlcRequest& request, CycleOutcome& out) {
  if (Step stop = requireConfig()) return stop;
  const auto& calibration = pick_.config().calibration;
  if (!calibration) return Stop{ResultCode::kCalibrationMissing, "no calibration active"};
  if (!calibration->flange_T_target) {
    return Stop{ResultCode::kCalibrationMissing,
                "the active calibration has no flange_T_target (the board on the flange)"};
  }
  if (!request.base_T_flange) {
    return Stop{ResultCode::kInvalidRobotPose, "robot_* is not a valid pose"};
  }
  frames_.setFlangePose(request.base_T_flange);
  const LocateSpec spec = boardSpec(calibration->camera, "the calibration",
                                    pick_.config().max_reprojection_rms_px);
  Located located = grabAndLocate(frames_, spec);
  takeMeasurements(located, out);
  if (!located.ok()) return Stop{located.code, std::move(located.detail)};
  // The research report's Table 1 check: where the camera says the flange is.
  const geometry::Transform base_T_flange_predicted = calibration->base_T_camera *
                                                      located.camera_T_target *
                                                      calibration->flange_T_target->inverse();
  const double error_mm =
      geometry::translationDistance(base_T_flange_predicted, *request.base_T_flange);
  const double error_deg = geometry::rotationAngleDeg(base_T_flange_predicted,
                                                      *request.base_T_flange);
  const bool drift = error_mm > config_->drift_warning_mm || error_deg > config_->drift_warning_deg;
  {
    const std::lock_guard lock(mutex_);
    registers_.check_error_mm = error_mm;
    registers_.check_error_deg = error_deg;
    registers_.drift_warning = drift;
    publishLocked();
  }
  out.detail = "check error " + fixed(error_mm, 3) + " mm " + fixed(error_deg, 4) + " deg";
  if (drift) {
    warning("check_pose: drift warning: " + out.detail + " exceeds " +
            fixed(config_->drift_warning_mm, 3) + " mm / " + fixed(config_->drift_warning_deg, 4) +
            " deg (commissioning.drift_warning_mm / _deg); was the camera moved?");
  }
  return std::nullopt;
}

Commissioning::Step Commissioning::teach(const PlcRequest& request, CycleOutcome& out) {
  const Job* job = pick_.findJob(request.job);
  if (job == nullptr) {
    return Stop{ResultCode::kUnknownJob, "job " + std::to_string(request.job) + " is not configured"};
  }
  const auto& calibration = pick_.config().calibration;
  if (!calibration) return Stop{ResultCode::kCalibrationMissing, "no calibration active"};
  if (!request.base_T_flange) {
    return Stop{ResultCode::kInvalidRobotPose, "robot_* is not a valid pose"};
  }
  // robot_* is the grasp itself: one the workspace refuses would make every later pick refused.
  if (auto problem = checkSetpoint(pick_.config().workspace, *request.base_T_flange)) {
    return Stop{problem->code, "the grasp pose in robot_*: " + problem->detail};
  }
  frames_.setFlangePose(std::nullopt);  // the frame is of the work piece
  LocateSpec spec;
  spec.target = &job->target;
  spec.object_points = &pick_.objectPoints(*job);
  spec.camera = &calibration->camera;
  spec.what = "job " + std::to_string(job->id) + " target";
  spec.camera_what = "the calibration";
  spec.grab_timeout = pick_.grabTimeout();
  spec.max_rms_px = pick_.config().max_reprojection_rms_px;
  Located located = grabAndLocate(frames_, spec);
  takeMeasurements(located, out);
  if (!located.ok()) return Stop{located.code, std::move(located.detail)};
  // eq. (3) solved for the grasp: work_T_flange = inverse(base_T_camera * camera_T_work) * G_RH.
  const geometry::Transform base_T_work = calibration->base_T_camera * located.camera_T_target;
  const geometry::Transform work_T_flange = base_T_work.inverse() * *request.base_T_flange;
  try {
    auto grasps = store_.readGrasps();
    grasps[job->id] = work_T_flange;
    store_.writeGrasps(grasps);
  } catch (const InputError& e) {
    warning(std::string("teach_grasp: ") + e.what());
    return Stop{ResultCode::kStorageError, e.what()};
  }
  pick_.setGrasp(job->id, work_T_flange);
  out.detail = "job " + std::to_string(job->id) + " grasp taught: work_T_flange " +
               poseText(work_T_flange);
  notice("teach_grasp: " + out.detail + " (saved in " + store_.graspsFile().string() + ")");
  return std::nullopt;
}

}  // namespace pickcell::cell
