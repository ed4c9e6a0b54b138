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

}  // namespace

CellController::CellController(RegisterBank& bank, PickCycle& cycle, ControllerHooks hooks)
    : CellController(bank, cycle, std::move(hooks), ControllerOptions{}) {}

CellController::CellController(RegisterBank& bank, PickCycle& cycle, ControllerHooks hooks,
                               ControllerOptions options)
    : bank_(bank), cycle_(cycle), hooks_(std::move(hooks)), options_(options) {
  hang_timeout_ = options_.hang_timeout.count() > 0
                      ? options_.hang_timeout
                      : cycle_.config().grab_timeout + kProcessingAllowance;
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
  enterState(CellState::kBooting, ResultCode::kSuccess, "starting");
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

void CellController::enterState(CellState state, ResultCode fault_code, const std::string& why) {
  bank_.publishState(state, fault_code);
  const bool changed = !status_reported_ || state != state_.load() || fault_code != fault_code_;
  status_reported_ = true;
  state_.store(state);
  fault_code_ = fault_code;
  fault_detail_ = why;
  if (state == CellState::kFault && fault_code == ResultCode::kCameraFault) {
    next_probe_ = Clock::now() + options_.fault_probe_interval;
  }
  if (!changed || !hooks_.status) return;
  std::string text;
  switch (state) {
    case CellState::kBooting:
      text = "booting";
      break;
    case CellState::kReady: {
      const auto jobs = cycle_.config().jobs.size();
      text = "ready: " + std::to_string(jobs) + (jobs == 1 ? " job" : " jobs");
      const std::string camera = cycle_.cameraName();
      if (!camera.empty()) text += ", camera " + camera;
      break;
    }
    case CellState::kBusy:
      text = "busy";
      break;
    case CellState::kFault:
      text = "fault: " + std::string(resultCodeName(fault_code)) + (why.empty() ? "" : ": " + why);
      break;
  }
  hooks_.status(state, text);
}

void CellController::reportDone(const CycleOutcome& outcome) {
  if (hooks_.cycle_done) hooks_.cycle_done(outcome);
}

void CellController::boot() {
  if (!cycle_.hasCalibration()) {
    enterState(CellState::kFault, ResultCode::kCalibrationMissing,
               "no calibration loaded; every request is answered calibration_missing");
    return;
  }
  if (options_.probe_camera_at_start) {
    std::string problem;
    markAlive();
    const bool ok = cycle_.probeCamera(cycle_.config().grab_timeout, &problem);
    markAlive();
    if (!ok) {
      enterState(CellState::kFault, ResultCode::kCameraFault, problem);
      return;
    }
  }
  enterState(CellState::kReady, ResultCode::kSuccess, {});
}

void CellController::probe() {
  std::string problem;
  markAlive();
  const bool ok = cycle_.probeCamera(options_.probe_timeout, &problem);
  markAlive();
  if (ok) {
    enterState(CellState::kReady, ResultCode::kSuccess, {});
  } else {
    fault_detail_ = problem;
    next_probe_ = Clock::now() + options_.fault_probe_interval;
  }
}

void CellController::cycleLoop() {
  boot();
  while (!stop_.load()) {
    markAlive();
    auto wait = options_.idle_poll;
    if (state_.load() == CellState::kFault && fault_code_ == ResultCode::kCameraFault) {
      const auto now = Clock::now();
      if (now >= next_probe_) {
        probe();
        continue;
      }
      wait = std::min(wait, std::chrono::ceil<std::chrono::milliseconds>(next_probe_ - now));
    }
    // seen_ starts at 0, so a request the PLC wrote before start() is served after booting.
    const auto request = bank_.waitForRequest(seen_, wait);
    if (!request) continue;
    seen_ = request->generation;
    handleRequest(*request);
  }
}

void CellController::answerNow(const PlcRequest& request, ResultCode code,
                               const std::string& detail) {
  CycleOutcome outcome;
  outcome.result.response_id = request.request_id;
  outcome.result.generation = request.generation;
  outcome.result.code = code;
  outcome.result.command = request.command;
  outcome.result.job = request.job;
  outcome.detail = detail;
  // A stale publish means a newer request is already waiting; the loop answers it next.
  outcome.published = bank_.publishResult(outcome.result, state_.load()) != PublishOutcome::kStale;
  reportDone(outcome);
}

void CellController::answerBusy(CellState next_state, ResultCode fault_code,
                                std::uint16_t running_id) {
  for (int attempt = 0; attempt < kMaxBusyAnswers; ++attempt) {
    const PlcRequest latest = bank_.readRequest();
    CycleOutcome busy;
    busy.result.response_id = latest.request_id;
    busy.result.generation = latest.generation;
    busy.result.code = ResultCode::kBusy;
    busy.result.command = latest.command;
    busy.result.job = latest.job;
    busy.detail = "request " + std::to_string(latest.request_id) + " arrived while request " +
                  std::to_string(running_id) + " was running";
    if (bank_.publishResult(busy.result, next_state) != PublishOutcome::kStale) {
      busy.published = true;
      seen_ = latest.generation;
      reportDone(busy);
      return;
    }
  }
  // Still changing: leave the newest request unseen so the loop serves it normally.
  bank_.publishState(next_state, fault_code);
}

void CellController::handleRequest(const PlcRequest& request) {
  if (state_.load() == CellState::kFault) {
    if (fault_code_ == ResultCode::kCameraFault) {
      answerNow(request, ResultCode::kCameraFault, "camera fault: " + fault_detail_);
      return;
    }
    // No calibration: the cycle answers without grabbing (command, job, then calibration).
    CycleOutcome outcome = cycle_.run(request);
    outcome.published =
        bank_.publishResult(outcome.result, CellState::kFault) != PublishOutcome::kStale;
    reportDone(outcome);
    return;
  }

  if (!bank_.beginRequest(request)) return;  // a newer request is waiting; the loop reads it
  state_.store(CellState::kBusy);
  markAlive();
  CycleOutcome outcome = cycle_.run(request);
  markAlive();

  const bool camera_lost = outcome.result.code == ResultCode::kCameraFault;
  const CellState next_state = camera_lost ? CellState::kFault : CellState::kReady;
  const ResultCode fault_code = camera_lost ? ResultCode::kCameraFault : ResultCode::kSuccess;
  // Set fault_code first so that the answer and state fault appear together with it.
  if (camera_lost) bank_.publishState(CellState::kBusy, fault_code);
  const PublishOutcome published = bank_.publishResult(outcome.result, next_state);
  outcome.published = published != PublishOutcome::kStale;
  if (published == PublishOutcome::kEncodingFailed) {
    outcome.detail = "setpoint not encodable in the register format; published as internal_error";
    outcome.result.code = ResultCode::kInternalError;
  }
  reportDone(outcome);
  if (!outcome.published) answerBusy(next_state, fault_code, request.request_id);

  if (camera_lost) {
    enterState(CellState::kFault, ResultCode::kCameraFault, outcome.detail);
  } else {
    state_.store(CellState::kReady);
  }
}

void CellController::heartbeatLoop() {
  const std::chrono::milliseconds period{bank_.options().heartbeat_period_ms};
  auto next_tick = Clock::now();
  auto next_watchdog = Clock::now();
  std::unique_lock lock(heartbeat_mutex_);
  while (!stop_.load()) {
    const auto now = Clock::now();
    const bool alive = loopAlive();
    if (now >= next_tick) {
      if (alive) bank_.tickHeartbeat();
      next_tick += period;
      if (next_tick <= now) next_tick = now + period;  // no burst of ticks after a stall
    }
    if (now >= next_watchdog) {
      if (alive && hooks_.watchdog) {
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
