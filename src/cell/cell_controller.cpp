#include "cell/cell_controller.hpp"

#include <algorithm>
#include <utility>

namespace pickcell::cell {
namespace {

// Extra time a cycle may take beyond its grab before the loop counts as hung: detection and PnP
// take well under a second on full-HD images, so 5 s only trips on a real hang.
constexpr std::chrono::milliseconds kProcessingAllowance{5000};

// Bounds the kBusy answers in a row when the PLC keeps changing request_id faster than we can
// publish; the newest request is then served by the loop like any other.
constexpr int kMaxBusyAnswers = 16;

constexpr const char* kNoCalibrationDetail =
    "no calibration active; picks are answered calibration_missing, commissioning commands "
    "are served";

}  // namespace

CellController::CellController(RegisterBank& bank, RequestHandler& cycle, ControllerHooks hooks)
    : CellController(bank, cycle, std::move(hooks), ControllerOptions{}) {}

CellController::CellController(RegisterBank& bank, RequestHandler& cycle, ControllerHooks hooks,
                               ControllerOptions options)
    : bank_(bank), cycle_(cycle), hooks_(std::move(hooks)), options_(options) {
  hang_timeout_ = options_.hang_timeout.count() > 0
                      ? options_.hang_timeout
                      : cycle_.grabTimeout() + kProcessingAllowance;
  if (hooks_.watchdog_interval.count() <= 0) hooks_.watchdog_interval = std::chrono::seconds(1);
  if (options_.idle_poll.count() <= 0) options_.idle_poll = std::chrono::milliseconds(50);
}

CellController::~CellController() {
  stop();
}

void CellController::start() {
  const std::lock_guard lock(lifecycle_mutex_);
  if (started_.exchange(true)) return;
  markAlive();
  dispatch(ControllerEvent::kStart);
  cycle_thread_ = std::thread([this] { cycleLoop(); });
  heartbeat_thread_ = std::thread([this] { heartbeatLoop(); });
}

void CellController::stop() {
  stop_.store(true);
  bank_.wakeWaiters();
  { const std::lock_guard lock(heartbeat_mutex_); }
  heartbeat_wake_.notify_all();
  const auto self = std::this_thread::get_id();
  const std::lock_guard lock(lifecycle_mutex_);
  // A hook calling stop() runs on one of our threads: it cannot join itself, the flag suffices.
  if (self == cycle_thread_.get_id() || self == heartbeat_thread_.get_id()) return;
  if (cycle_thread_.joinable()) cycle_thread_.join();
  if (heartbeat_thread_.joinable()) heartbeat_thread_.join();
}

bool CellController::running() const {
  return started_.load() && !stop_.load();
}

bool CellController::loopAlive() const {
  const Clock::time_point alive{Clock::duration{alive_at_.load()}};
  return Clock::now() - alive <= hang_timeout_;
}

void CellController::dispatch(ControllerEvent event) {
  std::optional<ControllerEvent> pending = event;
  while (pending) {
    const Transition transition = next(mode_.load(), *pending);
    mode_.store(transition.next);
    if (const auto published = publishedState(transition.next)) state_.store(published->state);
    pending = execute(transition);
  }
}

std::optional<ControllerEvent> CellController::execute(const Transition& transition) {
  using A = ControllerAction;
  const ActionSet& actions = transition.actions;
  const PublishedState target =
      publishedState(transition.next).value_or(PublishedState{state_.load(), ResultCode::kSuccess});
  std::optional<ControllerEvent> follow_up;
  // Fault code first, so that the answer and state fault appear together with it.
  if (actions.has(A::kPublishFaultCode)) bank_.publishState(CellState::kBusy, target.fault_code);
  if (actions.has(A::kPublishResult)) publishCycleResult(target.state);
  if (actions.has(A::kAnswerBusy) && !outcome_.published) answerBusy(target, request_.request_id);
  if (actions.has(A::kAnswerCameraFault)) {
    answerNow(target.state, ResultCode::kCameraFault, "camera fault: " + fault_detail_);
  }
  // A refused request means a newer one is waiting; the loop reads it next.
  if (actions.has(A::kBeginRequest) && bank_.beginRequest(request_)) {
    follow_up = ControllerEvent::kRequestAccepted;
  }
  if (actions.has(A::kRunCycle)) follow_up = runCycle();
  if (actions.has(A::kBootProbe)) {
    follow_up = options_.probe_camera_at_start ? probe(cycle_.grabTimeout()) : usableCamera();
  }
  if (actions.has(A::kProbeCamera)) follow_up = probe(options_.probe_timeout);
  if (actions.has(A::kPublishState)) bank_.publishState(target.state, target.fault_code);
  if (actions.has(A::kScheduleProbe)) next_probe_ = Clock::now() + options_.fault_probe_interval;
  if (actions.has(A::kReportStatus)) reportStatus(transition.next);
  // kTickHeartbeat and kNotifyWatchdog belong to the heartbeat thread's events: heartbeatLoop().
  return follow_up;
}

void CellController::reportStatus(ControllerState state) {
  if (!hooks_.status) return;
  const PublishedState published = publishedState(state).value_or(PublishedState{});
  std::string text;
  switch (published.state) {
    case CellState::kBooting:
      text = "booting";
      break;
    case CellState::kReady:
      text = "ready: " + cycle_.readyText();
      break;
    case CellState::kBusy:
      text = "busy";
      break;
    case CellState::kFault:
      text = "fault: " + std::string(resultCodeName(published.fault_code)) +
             (fault_detail_.empty() ? "" : ": " + fault_detail_);
      break;
  }
  // Transitions after every cycle report the resting state; only a change is news.
  if (text == last_status_) return;
  last_status_ = text;
  hooks_.status(published.state, text);
}

void CellController::reportDone(const CycleOutcome& outcome) {
  if (hooks_.cycle_done) hooks_.cycle_done(outcome);
}

ControllerEvent CellController::probe(std::chrono::milliseconds timeout) {
  std::string problem;
  markAlive();
  const bool ok = cycle_.probeCamera(timeout, &problem);
  markAlive();
  if (ok) return usableCamera();
  fault_detail_ = problem;
  return ControllerEvent::kProbeFailed;
}

// With a usable camera the cell is ready, unless no calibration is active.
ControllerEvent CellController::usableCamera() {
  if (cycle_.hasCalibration()) return ControllerEvent::kProbeOk;
  fault_detail_ = kNoCalibrationDetail;
  return ControllerEvent::kCalibrationMissing;
}

void CellController::cycleLoop() {
  dispatch(ControllerEvent::kBootDone);
  while (!stop_.load()) {
    markAlive();
    if (hooks_.between_cycles) hooks_.between_cycles();
    if (const auto event = waitForEvent()) dispatch(*event);
  }
  dispatch(ControllerEvent::kShutdown);
}

std::optional<ControllerEvent> CellController::waitForEvent() {
  auto wait = options_.idle_poll;
  if (mode_.load() == ControllerState::kCameraFault) {
    const auto now = Clock::now();
    if (now >= next_probe_) return ControllerEvent::kProbeDue;
    wait = std::min(wait, std::chrono::ceil<std::chrono::milliseconds>(next_probe_ - now));
  }
  // seen_ starts at 0, so a request the PLC wrote before start() is served after booting.
  const auto request = bank_.waitForRequest(seen_, wait);
  if (!request) return std::nullopt;
  seen_ = request->generation;
  request_ = *request;
  return ControllerEvent::kRequestArrived;
}

ControllerEvent CellController::runCycle() {
  markAlive();
  outcome_ = cycle_.run(request_);
  markAlive();
  switch (outcome_.result.code) {
    case ResultCode::kCameraFault:
      fault_detail_ = outcome_.detail;
      return ControllerEvent::kCameraLost;
    default:
      break;
  }
  if (!cycle_.hasCalibration()) {
    fault_detail_ = kNoCalibrationDetail;
    return ControllerEvent::kCycleDoneUncalibrated;
  }
  return outcome_.result.code == ResultCode::kSuccess ? ControllerEvent::kCycleSucceeded
                                                      : ControllerEvent::kCycleFailed;
}

void CellController::publishCycleResult(CellState next_state) {
  const PublishOutcome published = bank_.publishResult(outcome_.result, next_state);
  outcome_.published = published != PublishOutcome::kStale;
  if (published == PublishOutcome::kEncodingFailed) {
    outcome_.detail = "setpoint not encodable in the register format; published as internal_error";
    outcome_.result.code = ResultCode::kInternalError;
  }
  reportDone(outcome_);
}

void CellController::answerNow(CellState state, ResultCode code, const std::string& detail) {
  CycleOutcome outcome = answering(request_);
  outcome.result.code = code;
  outcome.detail = detail;
  // A stale publish means a newer request is already waiting; the loop answers it next.
  outcome.published = bank_.publishResult(outcome.result, state) != PublishOutcome::kStale;
  reportDone(outcome);
}

void CellController::answerBusy(PublishedState next_state, std::uint16_t running_id) {
  for (int attempt = 0; attempt < kMaxBusyAnswers; ++attempt) {
    const PlcRequest latest = bank_.readRequest();
    CycleOutcome busy = answering(latest);
    busy.result.code = ResultCode::kBusy;
    busy.detail = "request " + std::to_string(latest.request_id) + " arrived while request " +
                  std::to_string(running_id) + " was running";
    if (bank_.publishResult(busy.result, next_state.state) != PublishOutcome::kStale) {
      busy.published = true;
      seen_ = latest.generation;
      reportDone(busy);
      return;
    }
  }
  // Still changing: leave the newest request unseen so the loop serves it normally.
  bank_.publishState(next_state.state, next_state.fault_code);
}

// The heartbeat thread raises kHeartbeatDue and kWatchdogDue only while the cycle loop is alive,
// and carries out their actions itself (the cycle thread's state is not touched here).
void CellController::heartbeatLoop() {
  using A = ControllerAction;
  const std::chrono::milliseconds period{bank_.options().heartbeat_period_ms};
  auto next_tick = Clock::now();
  auto next_watchdog = Clock::now();
  std::unique_lock lock(heartbeat_mutex_);
  while (!stop_.load()) {
    const auto now = Clock::now();
    const bool alive = loopAlive();
    if (now >= next_tick) {
      if (alive && heartbeatActions(ControllerEvent::kHeartbeatDue).has(A::kTickHeartbeat)) {
        bank_.tickHeartbeat();
      }
      next_tick += period;
      if (next_tick <= now) next_tick = now + period;  // no burst of ticks after a stall
    }
    if (now >= next_watchdog) {
      const bool notify = heartbeatActions(ControllerEvent::kWatchdogDue).has(A::kNotifyWatchdog);
      if (alive && notify && hooks_.watchdog) {
        lock.unlock();
        hooks_.watchdog();
        lock.lock();
      }
      next_watchdog = now + hooks_.watchdog_interval;
    }
    heartbeat_wake_.wait_until(lock, std::min(next_tick, next_watchdog),
                               [this] { return stop_.load(); });
  }
}

}  // namespace pickcell::cell
