#include "cell/controller_transitions.hpp"

namespace pickcell::cell {
namespace {

using S = ControllerState;
using E = ControllerEvent;
using A = ControllerAction;

// Every state's rows list every event, so that a new event without a decision does not compile
// (-Wswitch, warnings are errors). "Ignored" rows keep the state and do nothing.

Transition fromBooting(E event) {
  const Transition ignored{S::kBooting, {}};
  switch (event) {
    case E::kStart:
      return {S::kBooting, {A::kPublishState, A::kReportStatus}};
    case E::kBootDone:
      return {S::kBooting, {A::kBootProbe}};
    case E::kCalibrationMissing:
      return {S::kNoCalibration, {A::kPublishState, A::kReportStatus}};
    case E::kProbeOk:
      return {S::kReady, {A::kPublishState, A::kReportStatus}};
    case E::kProbeFailed:
      return {S::kCameraFault, {A::kPublishState, A::kScheduleProbe, A::kReportStatus}};
    case E::kHeartbeatDue:
      return {S::kBooting, {A::kTickHeartbeat}};
    case E::kWatchdogDue:
      return {S::kBooting, {A::kNotifyWatchdog}};
    case E::kShutdown:
      return {S::kStopped, {}};
    case E::kRequestArrived:  // stays pending: served once booting ends
    case E::kProbeDue:
    case E::kRequestAccepted:
    case E::kCycleSucceeded:
    case E::kCycleFailed:
    case E::kCycleDoneUncalibrated:
    case E::kCameraLost:
      return ignored;
  }
  return ignored;
}

Transition fromReady(E event) {
  const Transition ignored{S::kReady, {}};
  switch (event) {
    case E::kRequestArrived:
      return {S::kReady, {A::kBeginRequest}};
    case E::kRequestAccepted:
      return {S::kBusy, {A::kRunCycle}};
    case E::kHeartbeatDue:
      return {S::kReady, {A::kTickHeartbeat}};
    case E::kWatchdogDue:
      return {S::kReady, {A::kNotifyWatchdog}};
    case E::kShutdown:
      return {S::kStopped, {}};
    case E::kStart:
    case E::kBootDone:
    case E::kCalibrationMissing:
    case E::kProbeOk:
    case E::kProbeFailed:
    case E::kProbeDue:
    case E::kCycleSucceeded:
    case E::kCycleFailed:
    case E::kCycleDoneUncalibrated:
    case E::kCameraLost:
      return ignored;
  }
  return ignored;
}

Transition fromBusy(E event) {
  const Transition ignored{S::kBusy, {}};
  switch (event) {
    case E::kCycleSucceeded:
    case E::kCycleFailed:  // report status: the cycle may have changed the calibration
      return {S::kReady, {A::kPublishResult, A::kAnswerBusy, A::kReportStatus}};
    case E::kCycleDoneUncalibrated:
      return {S::kNoCalibration, {A::kPublishResult, A::kAnswerBusy, A::kReportStatus}};
    case E::kCameraLost:
      return {S::kCameraFault,
              {A::kPublishFaultCode, A::kPublishResult, A::kAnswerBusy, A::kPublishState,
               A::kScheduleProbe, A::kReportStatus}};
    case E::kHeartbeatDue:
      return {S::kBusy, {A::kTickHeartbeat}};
    case E::kWatchdogDue:
      return {S::kBusy, {A::kNotifyWatchdog}};
    case E::kRequestArrived:  // answered kBusy when the cycle ends (kAnswerBusy)
    case E::kShutdown:        // the running cycle finishes and is published first
    case E::kStart:
    case E::kBootDone:
    case E::kCalibrationMissing:
    case E::kProbeOk:
    case E::kProbeFailed:
    case E::kProbeDue:
    case E::kRequestAccepted:
      return ignored;
  }
  return ignored;
}

Transition fromCameraFault(E event) {
  const Transition ignored{S::kCameraFault, {}};
  switch (event) {
    case E::kProbeDue:
      return {S::kCameraFault, {A::kProbeCamera}};
    case E::kProbeOk:
      return {S::kReady, {A::kPublishState, A::kReportStatus}};
    case E::kCalibrationMissing:  // the camera is back, but no calibration is active
      return {S::kNoCalibration, {A::kPublishState, A::kReportStatus}};
    case E::kProbeFailed:
      return {S::kCameraFault, {A::kScheduleProbe}};
    case E::kRequestArrived:
      return {S::kCameraFault, {A::kAnswerCameraFault}};
    case E::kHeartbeatDue:
      return {S::kCameraFault, {A::kTickHeartbeat}};
    case E::kWatchdogDue:
      return {S::kCameraFault, {A::kNotifyWatchdog}};
    case E::kShutdown:
      return {S::kStopped, {}};
    case E::kStart:
    case E::kBootDone:
    case E::kRequestAccepted:
    case E::kCycleSucceeded:
    case E::kCycleFailed:
    case E::kCycleDoneUncalibrated:
    case E::kCameraLost:
      return ignored;
  }
  return ignored;
}

Transition fromNoCalibration(E event) {
  const Transition ignored{S::kNoCalibration, {}};
  switch (event) {
    case E::kRequestArrived:  // served as in ready: commissioning needs the camera
      return {S::kNoCalibration, {A::kBeginRequest}};
    case E::kRequestAccepted:
      return {S::kBusy, {A::kRunCycle}};
    case E::kHeartbeatDue:
      return {S::kNoCalibration, {A::kTickHeartbeat}};
    case E::kWatchdogDue:
      return {S::kNoCalibration, {A::kNotifyWatchdog}};
    case E::kShutdown:
      return {S::kStopped, {}};
    case E::kStart:
    case E::kBootDone:
    case E::kCalibrationMissing:
    case E::kProbeOk:
    case E::kProbeFailed:
    case E::kProbeDue:  // the camera is probed in camera fault only
    case E::kCycleSucceeded:
    case E::kCycleFailed:
    case E::kCycleDoneUncalibrated:
    case E::kCameraLost:
      return ignored;
  }
  return ignored;
}

}  // namespace

Transition next(ControllerState state, ControllerEvent event) {
  switch (state) {
    case S::kBooting:
      return fromBooting(event);
    case S::kReady:
      return fromReady(event);
    case S::kBusy:
      return fromBusy(event);
    case S::kCameraFault:
      return fromCameraFault(event);
    case S::kNoCalibration:
      return fromNoCalibration(event);
    case S::kStopped:
      return {S::kStopped, {}};
  }
  return {state, {}};
}

std::optional<PublishedState> publishedState(ControllerState state) {
  switch (state) {
    case S::kBooting:
      return PublishedState{CellState::kBooting, ResultCode::kSuccess};
    case S::kReady:
      return PublishedState{CellState::kReady, ResultCode::kSuccess};
    case S::kBusy:
      return PublishedState{CellState::kBusy, ResultCode::kSuccess};
    case S::kCameraFault:
      return PublishedState{CellState::kFault, ResultCode::kCameraFault};
    case S::kNoCalibration:
      return PublishedState{CellState::kFault, ResultCode::kCalibrationMissing};
    case S::kStopped:
      return std::nullopt;
  }
  return std::nullopt;
}

std::string_view toString(ControllerState state) {
  switch (state) {
    case S::kBooting:
      return "booting";
    case S::kReady:
      return "ready";
    case S::kBusy:
      return "busy";
    case S::kCameraFault:
      return "camera_fault";
    case S::kNoCalibration:
      return "no_calibration";
    case S::kStopped:
      return "stopped";
  }
  return {};
}

std::string_view toString(ControllerEvent event) {
  switch (event) {
    case E::kStart:
      return "start";
    case E::kBootDone:
      return "boot_done";
    case E::kCalibrationMissing:
      return "calibration_missing";
    case E::kProbeOk:
      return "probe_ok";
    case E::kProbeFailed:
      return "probe_failed";
    case E::kProbeDue:
      return "probe_due";
    case E::kRequestArrived:
      return "request_arrived";
    case E::kRequestAccepted:
      return "request_accepted";
    case E::kCycleSucceeded:
      return "cycle_succeeded";
    case E::kCycleFailed:
      return "cycle_failed";
    case E::kCycleDoneUncalibrated:
      return "cycle_done_uncalibrated";
    case E::kCameraLost:
      return "camera_lost";
    case E::kHeartbeatDue:
      return "heartbeat_due";
    case E::kWatchdogDue:
      return "watchdog_due";
    case E::kShutdown:
      return "shutdown";
  }
  return {};
}

std::string_view toString(ControllerAction action) {
  switch (action) {
    case A::kPublishFaultCode:
      return "publish_fault_code";
    case A::kPublishResult:
      return "publish_result";
    case A::kAnswerBusy:
      return "answer_busy";
    case A::kAnswerCameraFault:
      return "answer_camera_fault";
    case A::kBeginRequest:
      return "begin_request";
    case A::kRunCycle:
      return "run_cycle";
    case A::kBootProbe:
      return "boot_probe";
    case A::kProbeCamera:
      return "probe_camera";
    case A::kPublishState:
      return "publish_state";
    case A::kScheduleProbe:
      return "schedule_probe";
    case A::kReportStatus:
      return "report_status";
    case A::kTickHeartbeat:
      return "tick_heartbeat";
    case A::kNotifyWatchdog:
      return "notify_watchdog";
  }
  return {};
}

std::string toString(ActionSet actions) {
  std::string text;
  for (unsigned i = 0; i < 32; ++i) {
    const auto action = static_cast<ControllerAction>(i);
    if (toString(action).empty() || !actions.has(action)) continue;
    if (!text.empty()) text += '+';
    text += toString(action);
  }
  return text.empty() ? "-" : text;
}

}  // namespace pickcell::cell
