// CellController's state machine as one pure function: (state, event) -> (next state, actions).
// No I/O, no threads, no clock: the controller turns what happened (a probe's answer, a request in
// the bank, a finished cycle, a timer) into an event, asks next() and carries out the actions.
//
//   state          event                  next           actions
//   booting        start                  booting        publish state, report status
//   booting        boot done              booting        boot probe
//   booting        calibration missing    no calib.      publish state, report status
//   booting        probe ok               ready          publish state, report status
//   booting        probe failed           camera fault   publish state, schedule probe, status
//   ready          request arrived        ready          begin request
//   ready          request accepted       busy           run cycle
//   busy           cycle succeeded/failed ready          publish result, answer busy, status
//   busy           cycle done uncalib.    no calib.      publish result, answer busy, status
//   busy           camera lost            camera fault   publish fault code, publish result,
//                                                        answer busy, publish state, schedule
//                                                        probe, report status
//   camera fault   probe due              camera fault   probe camera
//   camera fault   probe ok               ready          publish state, report status
//   camera fault   calibration missing    no calib.      publish state, report status
//   camera fault   probe failed           camera fault   schedule probe
//   camera fault   request arrived        camera fault   answer camera fault
//   no calib.      request arrived        no calib.      begin request
//   no calib.      request accepted       busy           run cycle
//   any but stopped  heartbeat/watchdog due  same        tick heartbeat / notify watchdog
//   any but busy, stopped  shutdown       stopped        -
// "calibration missing" is what a good probe (or the start without a probe) reports when no
// calibration is active; "cycle done uncalibrated" ends a cycle (not a camera loss) after which
// none is active. Report status only reaches the hook when the status line changed.
// Every other pair leaves the state as it is and does nothing (tests/cell lists all of them).
// Notably: a request while booting stays pending and is served once booting ends; the loop does
// not read requests while busy (one written meanwhile is answered kBusy by "answer busy" when the
// cycle ends), and shutdown while busy waits for the cycle's result; stopped is final.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>

#include "cell/register_map.hpp"

namespace pickcell::cell {

/// The published CellState, with fault split by its cause, plus stopped.
enum class ControllerState : std::uint8_t {
  kBooting,        ///< start() until the calibration check and the start probe have answered
  kReady,          ///< waiting for a request
  kBusy,           ///< a pick cycle is running
  kCameraFault,    ///< fault, kCameraFault: the last grab failed; the camera is probed
  kNoCalibration,  ///< fault, kCalibrationMissing: picks are refused, commissioning is served
  kStopped,        ///< the cycle loop has ended; the registers keep the last state
};

enum class ControllerEvent : std::uint8_t {
  kStart,               ///< start() was called
  kBootDone,            ///< booting: the cycle loop runs, the start probe is next
  kCalibrationMissing,  ///< a probe was good (or skipped) but no calibration is active
  kProbeOk,             ///< a probe grab gave a usable frame (or the start probe is off)
  kProbeFailed,         ///< a probe grab failed
  kProbeDue,            ///< the camera-fault probe interval has passed
  kRequestArrived,      ///< the PLC wrote a new request_id
  kRequestAccepted,     ///< the bank accepted the request (no newer one was waiting)
  kCycleSucceeded,      ///< the pick cycle answered kSuccess
  kCycleFailed,         ///< the pick cycle answered another code than kSuccess, kCameraFault
  /// A cycle ended (not kCameraFault) and no calibration is active afterwards.
  kCycleDoneUncalibrated,
  kCameraLost,          ///< the pick cycle answered kCameraFault
  kHeartbeatDue,        ///< heartbeat thread: a heartbeat period has passed, the loop is alive
  kWatchdogDue,         ///< heartbeat thread: a watchdog interval has passed, the loop is alive
  kShutdown,            ///< stop() was called and the cycle loop is ending
};

/// What the controller does; it carries out a transition's actions in this (declaration) order.
/// Those marked "->" report how they went as the next event (at most one such per transition).
enum class ControllerAction : std::uint8_t {
  kPublishFaultCode,    ///< fault_code of the next state while state still reads busy
  kPublishResult,       ///< the cycle's result with the next state, one transaction; cycle_done
  kAnswerBusy,          ///< if that result was superseded: answer the newest request kBusy
  kAnswerCameraFault,   ///< answer the request kCameraFault at once
  kBeginRequest,        ///< accept the request in the bank -> kRequestAccepted, or no event
  kRunCycle,  ///< run the request -> kCycleSucceeded, kCycleFailed, kCycleDoneUncalibrated, or
              ///< kCameraLost
  kBootProbe,       ///< grab once (grab_timeout), unless the start probe is off -> probe ok/failed
  kProbeCamera,     ///< grab once (probe_timeout) -> kProbeOk or kProbeFailed
  kPublishState,    ///< state and fault_code of the next state
  kScheduleProbe,   ///< next camera probe in one fault_probe_interval
  kReportStatus,    ///< the status hook, with the next state's one-line status
  kTickHeartbeat,   ///< increment the heartbeat register
  kNotifyWatchdog,  ///< the watchdog hook (systemd WATCHDOG=1)
};

/// A small set of actions (a bitset over ControllerAction).
// ActionSet keeps one bit per action; kNotifyWatchdog is the last enumerator.
static_assert(static_cast<unsigned>(ControllerAction::kNotifyWatchdog) < 32,
              "ActionSet holds 32 bits");

class ActionSet {
 public:
  constexpr ActionSet() = default;
  constexpr ActionSet(std::initializer_list<ControllerAction> actions) {
    for (const ControllerAction action : actions) bits_ |= bit(action);
  }
  constexpr bool has(ControllerAction action) const { return (bits_ & bit(action)) != 0; }
  constexpr bool empty() const { return bits_ == 0; }
  constexpr std::uint32_t bits() const { return bits_; }
  friend constexpr bool operator==(ActionSet, ActionSet) = default;

 private:
  static constexpr std::uint32_t bit(ControllerAction action) {
    return std::uint32_t{1} << static_cast<unsigned>(action);
  }
  std::uint32_t bits_ = 0;
};

struct Transition {
  ControllerState next = ControllerState::kBooting;
  ActionSet actions;
  friend constexpr bool operator==(const Transition&, const Transition&) = default;
};

/// The controller's transition function. Pure; total over every (state, event) pair.
Transition next(ControllerState state, ControllerEvent event);

/// What the state registers read in `state`; nullopt for kStopped (they keep the last value).
struct PublishedState {
  CellState state = CellState::kBooting;
  ResultCode fault_code = ResultCode::kSuccess;
};
std::optional<PublishedState> publishedState(ControllerState state);

/// Names for logs and tests ("booting", "request_arrived", "publish_result", ...); empty for a
/// value that is no enumerator, so tests can enumerate the enums.
std::string_view toString(ControllerState state);
std::string_view toString(ControllerEvent event);
std::string_view toString(ControllerAction action);
/// The set's actions in execution order, e.g. "publish_state+report_status"; "-" when empty.
std::string toString(ActionSet actions);

}  // namespace pickcell::cell
