// The service's state machine over the register bank: booting -> ready <-> busy, fault while the
// camera is lost or the calibration is unusable, heartbeat while healthy. It owns the cycle
// thread; the Modbus server (drivers/modbus) serves the same RegisterBank from its own thread,
// so PLC reads never wait for image processing.
//
// States (the `state` register) and what a request gets in each:
//   booting  start() until the first camera probe has answered. Requests written meanwhile are
//            served once booting ends.
//   ready    a new request_id is accepted (state busy) and run by PickCycle; its result is
//            published with state ready (or fault for kCameraFault) in one transaction.
//   busy     a request_id written while busy is answered kBusy (response_id = that id) as soon
//            as the running cycle ends; the running cycle's own result is then never visible.
//   fault    fault_code kCalibrationMissing: no calibration is active. Requests are run as in
//            ready (state busy meanwhile): picks answer kCalibrationMissing without grabbing,
//            commissioning commands are served; the state returns to fault, or to ready once a
//            command (accept) has activated a calibration.
//            fault_code kCameraFault: the last grab failed. Every request is answered at once
//            with kCameraFault; the camera is probed about every fault_probe_interval and the
//            state returns to ready after a good frame.
// Heartbeat and watchdog: both come from the heartbeat thread and both stop when the cycle loop
// has not reported progress for hang_timeout (a cycle stuck in a driver), so the PLC sees a
// stalled heartbeat and systemd's watchdog restarts the service. They keep running in fault:
// fault means "alive, cannot pick", a stalled heartbeat means "dead or hung".
//
// Every transition comes from the one pure function next() (controller_transitions.hpp, with the
// whole table); this class turns what happens into events and carries out the actions.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "cell/controller_transitions.hpp"
#include "cell/pick_cycle.hpp"
#include "cell/register_bank.hpp"
#include "cell/request_handler.hpp"

namespace pickcell::cell {

/// Hooks are called from the controller's threads (watchdog: heartbeat thread; status and
/// cycle_done: the cycle thread, status also from start()); they must be thread-safe and quick.
/// A hook may call stop() (it then only signals); it must not call start().
struct ControllerHooks {
  /// Called at least every `watchdog_interval` while the cycle loop is alive (systemd
  /// WATCHDOG=1); stops when the loop hangs (see ControllerOptions::hang_timeout). May be empty.
  std::function<void()> watchdog;
  /// Called when the resting state changes (booting, ready, fault, and fault code changes) with a
  /// one-line status (systemd STATUS=), e.g. "ready: 3 jobs, camera sim". Not called for the
  /// ready -> busy -> ready of each request (cycle_done reports those). May be empty.
  std::function<void(CellState, const std::string&)> status;
  /// Called once per answered request (for the log), including kBusy answers and results that
  /// were superseded (published = false). May be empty.
  std::function<void(const CycleOutcome&)> cycle_done;
  /// Called on the cycle thread between two requests, never during one: after each handled
  /// event and at least every idle_poll while idle. For work that must not overlap a cycle (the
  /// daemon's SIGHUP reload, its calibration file check). Must be quick. May be empty.
  std::function<void()> between_cycles;
  std::chrono::milliseconds watchdog_interval{1000};
};

/// Timing of the controller; the defaults suit the daemon, tests shorten them.
struct ControllerOptions {
  /// Grab once while booting; a failed grab starts in fault (kCameraFault) instead of ready.
  bool probe_camera_at_start = true;
  /// In camera fault: time between probe grabs, and the timeout of one probe grab.
  std::chrono::milliseconds fault_probe_interval{1000};
  std::chrono::milliseconds probe_timeout{500};
  /// The cycle loop counts as hung (heartbeat and watchdog stop) when it has made no progress for
  /// this long. 0: the cycle's grab_timeout + 5 s (a grab plus generous processing time).
  std::chrono::milliseconds hang_timeout{0};
  /// How often the idle cycle loop wakes to report progress (it wakes at once on a request).
  std::chrono::milliseconds idle_poll{50};
};

class CellController {
 public:
  CellController(RegisterBank& bank, RequestHandler& cycle, ControllerHooks hooks);
  CellController(RegisterBank& bank, RequestHandler& cycle, ControllerHooks hooks,
                 ControllerOptions options);
  CellController(const CellController&) = delete;
  CellController& operator=(const CellController&) = delete;
  ~CellController();  ///< stops

  /// Publishes booting and starts the cycle and heartbeat threads; the cycle thread then goes
  /// ready, or fault (kCalibrationMissing without a calibration, kCameraFault when the start
  /// probe fails). Returns at once. A second call while running does nothing; after stop() the
  /// controller cannot be restarted (make a new one).
  void start();
  /// Finishes the running cycle (its result is published), then stops both threads and joins
  /// them. The registers keep their last state; the heartbeat stops. Safe to call twice and from
  /// any thread (e.g. a SIGTERM handler's waker); called from a hook it only signals (no join).
  void stop();
  bool running() const;
  /// The resting state the cycle loop is in (booting, ready or fault; busy while a cycle runs).
  CellState state() const { return state_.load(); }

 private:
  using Clock = std::chrono::steady_clock;

  void cycleLoop();
  void heartbeatLoop();
  /// Applies next() to the event, then each follow-up event the actions report, to completion.
  void dispatch(ControllerEvent event);
  /// Carries out one transition's actions in ControllerAction order; returns the follow-up event.
  std::optional<ControllerEvent> execute(const Transition& transition);
  /// The idle loop's next event: a due probe or a new request (nullopt: nothing within idle_poll).
  std::optional<ControllerEvent> waitForEvent();
  ControllerEvent runCycle();
  ControllerEvent probe(std::chrono::milliseconds timeout);
  ControllerEvent usableCamera();
  void publishCycleResult(CellState next_state);
  /// Answers request_ with `code` at once, publishing `state` with it.
  void answerNow(CellState state, ResultCode code, const std::string& detail);
  void answerBusy(PublishedState next, std::uint16_t running_id);
  void reportStatus(ControllerState state);
  /// The actions next() gives the heartbeat thread's event in the current state.
  ActionSet heartbeatActions(ControllerEvent event) const {
    return next(mode_.load(), event).actions;
  }
  void markAlive() { alive_at_.store(Clock::now().time_since_epoch().count()); }
  bool loopAlive() const;
  void reportDone(const CycleOutcome& outcome);

  RegisterBank& bank_;
  RequestHandler& cycle_;
  ControllerHooks hooks_;
  ControllerOptions options_;
  std::chrono::milliseconds hang_timeout_{0};

  std::atomic<bool> stop_{false};
  std::atomic<bool> started_{false};
  std::atomic<ControllerState> mode_{ControllerState::kBooting};  // written by dispatch() only
  std::atomic<CellState> state_{CellState::kBooting};
  // Written by start() before the threads exist, then by the cycle thread only:
  std::string fault_detail_;        // why the cell is in fault (status line, kCameraFault answers)
  std::string last_status_;         // the status hook's last line (it reports changes only)
  Clock::time_point next_probe_{};  // camera fault: when to probe next
  std::uint64_t seen_ = 0;          // last handled request generation
  PlcRequest request_;              // the request being handled
  CycleOutcome outcome_;            // the last cycle's outcome
  std::atomic<Clock::rep> alive_at_{0};

  std::mutex lifecycle_mutex_;  // start/stop
  std::mutex heartbeat_mutex_;  // with heartbeat_wake_: lets stop() end the heartbeat wait
  std::condition_variable heartbeat_wake_;
  std::thread cycle_thread_;
  std::thread heartbeat_thread_;
};

}  // namespace pickcell::cell
