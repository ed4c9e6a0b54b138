// The pick cycle (the research report's 3.2 and 3.3): one image of the work target in, one flange
// setpoint (or a documented result code) out:
//
//   detect the job's target -> PnP -> base_T_flange = base_T_camera * camera_T_work * work_T_flange
//   (the report's eq. (3), pick_chain.hpp) -> workspace check (workspace.hpp) -> result.
//
// Pure: no sockets, no camera SDK. Frames come through the small FrameSource interface, which
// the daemon adapts to a drivers/camera Camera and tests script. The cycle returns a status (a
// ResultCode in CycleResult), it never throws for bad data.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "cell/locate.hpp"
#include "cell/register_map.hpp"
#include "cell/request_handler.hpp"
#include "cell/requests.hpp"
#include "cell/workspace.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/overlay.hpp"
#include "vision/target.hpp"

namespace pickcell::cell {

/// A grabbed frame as the cycle sees it.
struct Frame {
  enum class Status { kOk, kTimeout, kDisconnected, kError };
  Status status = Status::kError;
  std::string message;  ///< why, when not ok
  cv::Mat image;        ///< CV_8UC1
  std::chrono::steady_clock::time_point timestamp{};
};

/// Where frames come from. Non-copyable; used from the cycle thread only.
class FrameSource {
 public:
  FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;
  virtual ~FrameSource() = default;
  /// Triggers and returns a frame exposed after the call. Never throws.
  virtual Frame grab(std::chrono::milliseconds timeout) = 0;
  /// Image size the camera delivers, for checking the calibration against it (0 if unknown).
  virtual int width() const = 0;
  virtual int height() const = 0;
  /// Short description for status lines and logs, e.g. "sim" or "gige 192.168.10.20".
  virtual std::string name() const { return {}; }
  /// Where the robot says its flange is for the next frames, when they are of the board on the
  /// flange (capture_sample, check_pose); nullopt for frames of the work piece. Only a simulated
  /// robot cell uses it (camera::Camera::setFlangePose); real cameras ignore it.
  virtual void setFlangePose(const std::optional<geometry::Transform>& base_T_flange) {
    static_cast<void>(base_T_flange);
  }
};

/// A work target and its grasp, selected by the PLC's `job` register.
struct Job {
  std::uint16_t id = 0;
  std::string name;
  vision::TargetSpec target;
  /// The grasp: the flange pose in the work target's frame when gripping (mm).
  geometry::Transform work_T_flange = geometry::Transform::Identity();
};

/// What the cycle knows about the camera: from the calibration file (eye-to-hand).
struct CellCalibration {
  vision::CameraIntrinsics camera;
  geometry::Transform base_T_camera = geometry::Transform::Identity();
  /// The calibration board on the flange, as solved with it (check_pose needs it); absent when
  /// the calibration came without one.
  std::optional<geometry::Transform> flange_T_target;
  /// 1-sigma of base_T_camera (largest axis), 0 if unknown; for status lines.
  double sigma_mm = 0;
  double sigma_deg = 0;
  std::string file;  ///< where it was read from, for logs
  /// From the calibration file (calibration::Provenance); empty when the file predates them.
  std::string created;  ///< UTC, ISO 8601
  std::string pickcell_version;
  std::string dataset_hash;
};

/// Keys named in configuration errors (InputError::key), as in the daemon's YAML: "jobs",
/// "jobs[i].id", "jobs[i].target", "jobs[i].work_T_flange" (i: index in `jobs`), the workspace's
/// (see validate(const Workspace&)), "cycle.grab_timeout_ms", "cycle.max_reprojection_rms_px",
/// "calibration.camera", "calibration.base_T_camera".
struct PickCycleConfig {
  /// At least one; ids unique.
  std::vector<Job> jobs;
  Workspace workspace;
  /// Absent: every locate-and-pick answers kCalibrationMissing (the service still runs).
  std::optional<CellCalibration> calibration;
  std::chrono::milliseconds grab_timeout{2000};
  /// A PnP fit worse than this (RMS, pixels) is kPoorDetection.
  double max_reprojection_rms_px = 1.0;
  /// Where the configuration came from (InputError::file); may be empty.
  std::string source;
};

/// Everything one cycle produced, for the register bank and the log.
struct CycleOutcome {
  CycleResult result;  ///< response_id/generation copied from the request
  std::string detail;  ///< human-readable reason for a non-success code
  geometry::Transform camera_T_work = geometry::Transform::Identity();
  double grab_ms = 0;
  double detect_ms = 0;
  double pnp_ms = 0;
  /// What the camera saw and what was found in it (Located::view), for the cycle records; null
  /// when the request grabbed no usable frame. Shared: handing it on copies no pixels.
  std::shared_ptr<const vision::FrameView> view;
  /// Set by CellController: false when the result was not written to the registers because the
  /// PLC had started a newer request meanwhile (that one is answered kBusy).
  bool published = false;
};

/// An outcome that answers `request`: its ids, command and job echoed, nothing else set yet.
CycleOutcome answering(const PlcRequest& request);

/// Copies what grabAndLocate() measured (times, RMS, camera_T_work, the view) into an outcome.
void takeMeasurements(const Located& located, CycleOutcome& out);

class PickCycle : public RequestHandler {
 public:
  /// Validates the configuration (see the keys above; unique job ids, usable targets, rigid
  /// transforms, the workspace by validate(const Workspace&), and the calibration's image size
  /// equal to the source's when the source knows it); throws pickcell::InputError naming the key.
  /// Without a calibration the cycle is still constructed: run() answers kCalibrationMissing.
  PickCycle(PickCycleConfig config, FrameSource& frames);
  PickCycle(const PickCycle&) = delete;
  PickCycle& operator=(const PickCycle&) = delete;

  /// Runs one request to completion: command and job checks, grab, detect, PnP, chain, limits.
  /// Checks in this order, the first failing one gives the code: command (kUnknownCommand), job
  /// (kUnknownJob), calibration (kCalibrationMissing), grab (kCameraFault), frame size equal to
  /// the calibration's (kCalibrationMissing), detection (kTargetNotFound), PnP (kPoorDetection),
  /// PnP RMS <= limit (kPoorDetection), workspace box (kOutsideWorkspace), tilt (kTiltLimit).
  /// The robot pose registers are not used by locate-and-pick, so an invalid robot pose is no
  /// error for it (kInvalidRobotPose is reserved for commands that need the pose).
  /// Never throws; an unexpected exception becomes kInternalError.
  CycleOutcome run(const PlcRequest& request) override;

  /// One grab, for checking that a lost camera is back (used by CellController in fault).
  /// Returns true for a usable frame, else false and the reason in `message` (may be null).
  bool probeCamera(std::chrono::milliseconds timeout, std::string* message) override;

  const PickCycleConfig& config() const { return config_; }
  bool hasCalibration() const override { return config_.calibration.has_value(); }
  std::chrono::milliseconds grabTimeout() const override { return config_.grab_timeout; }
  /// "N jobs, camera NAME".
  std::string readyText() const override;
  /// The source's name() (for status lines).
  std::string cameraName() const { return frames_.name(); }

  /// Replaces the active calibration (commissioning's accept and rollback); nullopt removes it.
  /// Validated as in the constructor: throws pickcell::InputError and keeps the old one.
  /// Call from the thread that runs run().
  void setCalibration(std::optional<CellCalibration> calibration);
  /// Replaces the whole configuration at once (the daemon's SIGHUP reload): jobs, workspace,
  /// limits and calibration. Validated as in the constructor: throws pickcell::InputError and
  /// keeps the old one. Call from the thread that runs run(), between requests.
  void reconfigure(PickCycleConfig config);
  /// Replaces a job's grasp (teach_grasp). False (nothing changed) for an unknown job or a
  /// transform that is not rigid. Call from the thread that runs run().
  bool setGrasp(std::uint16_t job_id, const geometry::Transform& work_T_flange);
  /// The configured job with this id, or null.
  const Job* findJob(std::uint16_t id) const;
  /// The job's target points (objectPoints(job.target)); `job` must be one of config().jobs.
  const std::vector<Eigen::Vector3d>& objectPoints(const Job& job) const;

 private:
  /// Why a step of run() ends the cycle early.
  struct Stop {
    ResultCode code = ResultCode::kInternalError;
    std::string detail;
  };
  using Step = std::optional<Stop>;  ///< nullopt: go on with the next step

  // The steps of run(), in order; each fills in what it measured in `out`.
  Step runSteps(const PlcRequest& request, CycleOutcome& out);
  Step checkRequest(const PlcRequest& request, const Job*& job) const;
  Step locateWork(const Job& job, const vision::CameraIntrinsics& camera, CycleOutcome& out);

  PickCycleConfig config_;
  FrameSource& frames_;
  std::vector<std::vector<Eigen::Vector3d>> object_points_;  // per job, config_.jobs order
};

}  // namespace pickcell::cell
