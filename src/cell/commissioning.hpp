// Commissioning from the PLC: the commands 2..9 of the command table (register_map.hpp), served
// beside locate_and_pick, so an integrator calibrates and checks a cell from the robot program.
//
//   capture_sample  grab with the board on the flange, detect it whole, append (image, robot_*)
//                   to the capture set (capture_set.hpp)
//   clear_samples   archive the capture set, start an empty one
//   solve           calibrate the capture set in a background worker (solve_worker.hpp); the
//                   answer comes at once, the verdict when solve_state reads done
//   accept          the last solved calibration becomes the active one (state_store.hpp), if
//                   its verdict is ok; accept_override takes it whatever the verdict
//   rollback        the one active before the last accept becomes active again (also the
//                   configuration's own calibration)
//   check_pose      the research report's Table-1 check on one pose: flange predicted from the
//                   image and the active calibration, compared with robot_*
//   teach_grasp     the job's work_T_flange from the image of the work piece and robot_*
//
// Every misuse has its own result code and changes nothing. Commissioning is the controller's
// request handler: it passes locate_and_pick (and unknown commands) to the PickCycle.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "calibration/pose_plan.hpp"
#include "calibration/verdict.hpp"
#include "cell/capture_set.hpp"
#include "cell/pick_cycle.hpp"
#include "cell/register_bank.hpp"
#include "cell/request_handler.hpp"
#include "cell/state_store.hpp"

namespace pickcell::cell {

class SolveWorker;

/// The `commissioning:` section (keys named in configuration errors with that prefix).
struct CommissioningConfig {
  vision::TargetSpec target;       ///< the board on the flange
  vision::CameraIntrinsics camera;  ///< the lens as known; calibrated: false = refined by the solve
  int min_samples = 15;             ///< solve refuses fewer (too_few_samples); also the verdict's
  double drift_warning_mm = 0.5;    ///< check_pose sets drift_warning above either
  double drift_warning_deg = 0.1;
  /// capture_sample: a worse PnP fit with the known lens is poor_detection (datasheet lenses
  /// without distortion values fit worse than calibrated ones, hence looser than cycle's).
  double max_view_rms_px = 2.0;
  calibration::VerdictLimits verdict;  ///< min_samples is copied from above
  /// Poses to suggest in next_pose_*; absent: no suggestions (next_pose_index reads 65535).
  std::optional<calibration::PlanRequest> plan;
  int solver_threads = 1;  ///< threads of the background solve; 1 leaves a core to Modbus
};

struct CommissioningHooks {
  std::function<void(const std::string&)> notice;   ///< a state change worth the journal
  std::function<void(const std::string&)> warning;  ///< drift, storage problems, bad solves
};

class Commissioning : public RequestHandler {
 public:
  /// `config` absent: capture, clear, solve and check answer not_configured (accept, rollback
  /// and teach_grasp still work). `source` says where pick's initial calibration came from.
  /// Opens the capture set under the state directory (throws pickcell::InputError when it
  /// cannot be created or read) and publishes the commissioning registers.
  Commissioning(std::optional<CommissioningConfig> config, StateStore& store, PickCycle& pick,
                FrameSource& frames, RegisterBank& bank, CalibrationSource source,
                CommissioningHooks hooks = {});
  ~Commissioning() override;  ///< waits for a running solve

  CycleOutcome run(const PlcRequest& request) override;
  bool probeCamera(std::chrono::milliseconds timeout, std::string* message) override;
  bool hasCalibration() const override { return pick_.hasCalibration(); }
  std::chrono::milliseconds grabTimeout() const override { return pick_.grabTimeout(); }
  std::string readyText() const override { return pick_.readyText(); }

  /// After the pick cycle's calibration was replaced from outside (the daemon's SIGHUP reload):
  /// where it came from, for the `source` register. Call from the thread that runs run().
  void setCalibrationSource(CalibrationSource source);
  /// True while a background solve runs (tests and the benchmark wait on it).
  bool solving() const;
  /// A copy of the commissioning registers' values.
  CommissioningRegisters registers() const;

 private:
  struct Stop {
    ResultCode code = ResultCode::kInternalError;
    std::string detail;
  };
  using Step = std::optional<Stop>;

  Step runCommand(Command command, const PlcRequest& request, CycleOutcome& out);
  Step capture(const PlcRequest& request, CycleOutcome& out);
  Step clear();
  Step solve();
  Step accept(bool override_verdict);
  Step rollback();
  Step check(const PlcRequest& request, CycleOutcome& out);
  Step measureCheck(const PlcRequest& request, CycleOutcome& out);
  Step teach(const PlcRequest& request, CycleOutcome& out);
  Step requireConfig() const;
  /// Looking for the flange board with `camera` (named `camera_what` in messages).
  LocateSpec boardSpec(const vision::CameraIntrinsics& camera,
                       const std::string& camera_what, double max_rms_px) const;
  Step activate(const calibration::CalibrationRecord& record, const std::string& file);
  void onSolveDone();
  void clearSolveResultLocked();
  void skipSuggestionAt(const geometry::Transform& base_T_flange);
  bool nearPlanPose(std::size_t index, const geometry::Transform& base_T_flange) const;
  void suggestNextLocked(const std::optional<calibration::LabelledCovariance>& covariance);
  void publishLocked();
  void notice(const std::string& text) const;
  void warning(const std::string& text) const;

  std::optional<CommissioningConfig> config_;
  StateStore& store_;
  PickCycle& pick_;
  FrameSource& frames_;
  RegisterBank& bank_;
  CommissioningHooks hooks_;
  std::unique_ptr<CaptureSet> capture_;
  std::vector<Eigen::Vector3d> object_points_;  ///< of config_->target
  std::optional<calibration::Plan> plan_;
  /// Plan poses suggested and then not recorded (board not found there): never suggested again
  /// for this capture set, so a robot program that follows the suggestions cannot get stuck.
  std::set<std::size_t> plan_failed_;

  mutable std::mutex mutex_;  // registers_ and solved_: the cycle thread and the solve worker
  CommissioningRegisters registers_;
  /// The last solve's calibration, until accepted; nullopt when there is none to accept.
  std::optional<calibration::CalibrationRecord> solved_;
  calibration::Verdict solved_verdict_ = calibration::Verdict::kFailed;
  std::unique_ptr<SolveWorker> worker_;  // last: destroyed (joined) first
};

}  // namespace pickcell::cell
