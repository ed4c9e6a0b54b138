#include "cell/commissioning.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>

#include "cell/locate.hpp"
#include "cell/solve_worker.hpp"
#include "io/errors.hpp"

namespace pickcell::cell {
namespace {

using Clock = std::chrono::steady_clock;

// A planned pose counts as recorded when a capture is this close to it: the robot program may
// round or touch up the suggestion, and the plan only needs to know which region is covered.
constexpr double kPlanVisitedMm = 5.0;
constexpr double kPlanVisitedDeg = 2.0;

std::string fixed(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

bool isCommissioning(std::uint16_t command) {
  const std::optional<Command> known = knownCommand(command);
  return known && *known != Command::kLocateAndPick;
}

}  // namespace

Commissioning::Commissioning(std::optional<CommissioningConfig> config, StateStore& store,
                             PickCycle& pick, FrameSource& frames, RegisterBank& bank,
                             CalibrationSource source, CommissioningHooks hooks)
    : config_(std::move(config)),
      store_(store),
      pick_(pick),
      frames_(frames),
      bank_(bank),
      hooks_(std::move(hooks)) {
  if (config_) {
    config_->verdict.min_samples = config_->min_samples;
    object_points_ = vision::objectPoints(config_->target);
    capture_ = std::make_unique<CaptureSet>(store_.captureDirectory(), config_->target,
                                            config_->camera);
    if (!capture_->archivedAtOpen().empty()) {
      notice("the capture set was of another board or lens; archived as " +
             capture_->archivedAtOpen().string());
    }
    if (config_->plan) plan_ = calibration::planPoses(*config_->plan);
    if (plan_ && !plan_->ok) warning("commissioning.plan: no pose plan: " + plan_->message);
  }
  worker_ = std::make_unique<SolveWorker>([this] { onSolveDone(); });
  const std::lock_guard lock(mutex_);
  registers_.source = pick_.hasCalibration() ? source : CalibrationSource::kNone;
  registers_.sample_count = capture_ ? static_cast<std::uint16_t>(capture_->size()) : 0;
  registers_.check_error_mm = kNoCheckValue;
  registers_.check_error_deg = kNoCheckValue;
  suggestNextLocked(std::nullopt);
  publishLocked();
}

Commissioning::~Commissioning() = default;

bool Commissioning::solving() const {
  const std::lock_guard lock(mutex_);
  return registers_.solve_state == SolveState::kRunning;
}

void Commissioning::setCalibrationSource(CalibrationSource source) {
  const std::lock_guard lock(mutex_);
  registers_.source = pick_.hasCalibration() ? source : CalibrationSource::kNone;
  publishLocked();
}

CommissioningRegisters Commissioning::registers() const {
  const std::lock_guard lock(mutex_);
  return registers_;
}

bool Commissioning::probeCamera(std::chrono::milliseconds timeout, std::string* message) {
  return pick_.probeCamera(timeout, message);
}

CycleOutcome Commissioning::run(const PlcRequest& request) {
  if (!isCommissioning(request.command)) return pick_.run(request);
  const auto start = Clock::now();
  CycleOutcome out = answering(request);
  out.result.carries_setpoint = false;
  Step stop;
  try {
    stop = runCommand(static_cast<Command>(request.command), request, out);
  } catch (const std::exception& e) {
    stop = Stop{ResultCode::kInternalError, std::string("unexpected exception: ") + e.what()};
  }
  out.result.code = stop ? stop->code : ResultCode::kSuccess;
  if (stop) out.detail = std::move(stop->detail);
  out.result.cycle_time_ms = static_cast<std::uint32_t>(std::lround(
      std::chrono::duration<double, std::milli>(Clock::now() - start).count()));
  return out;
}

Commissioning::Step Commissioning::runCommand(Command command, const PlcRequest& request,
                                              CycleOutcome& out) {
  const bool solving_now = solving();
  switch (command) {
    case Command::kCaptureSample:
      if (solving_now) return Stop{ResultCode::kBusy, "a solve is running"};
      return capture(request, out);
    case Command::kClearSamples:
      if (solving_now) return Stop{ResultCode::kBusy, "a solve is running"};
      return clear();
    case Command::kSolve:
      if (solving_now) return Stop{ResultCode::kBusy, "a solve is already running"};
      return solve();
    case Command::kAccept:
    case Command::kAcceptOverride:
      if (solving_now) return Stop{ResultCode::kBusy, "a solve is running"};
      return accept(command == Command::kAcceptOverride);
    case Command::kRollback:
      if (solving_now) return Stop{ResultCode::kBusy, "a solve is running"};
      return rollback();
    case Command::kCheckPose:
      return check(request, out);
    case Command::kTeachGrasp:
      return teach(request, out);
    case Command::kNone:
    case Command::kLocateAndPick:
      break;
  }
  return Stop{ResultCode::kInternalError, "command not routed"};
}

Commissioning::Step Commissioning::requireConfig() const {
  if (config_) return std::nullopt;
  return Stop{ResultCode::kNotConfigured,
              "the configuration has no commissioning section (the board on the flange and the "
              "lens)"};
}

Commissioning::Step Commissioning::capture(const PlcRequest& request, CycleOutcome& out) {
  if (Step stop = requireConfig()) return stop;
  if (!request.base_T_flange) {
    return Stop{ResultCode::kInvalidRobotPose, "robot_* is not a valid pose"};
  }
  if (capture_->contains(*request.base_T_flange)) {
    return Stop{ResultCode::kDuplicatePose,
                "this robot pose is already in the capture set; move the robot first"};
  }
  frames_.setFlangePose(request.base_T_flange);
  LocateSpec spec = boardSpec(config_->camera, "commissioning.camera", config_->max_view_rms_px);
  spec.require_all_points = true;
  Located located = grabAndLocate(frames_, spec);
  takeMeasurements(located, out);
  if (!located.ok()) {
    skipSuggestionAt(*request.base_T_flange);
    return Stop{located.code, std::move(located.detail)};
  }
  try {
    capture_->append(located.image, *request.base_T_flange);
  } catch (const InputError& e) {
    warning(std::string("capture_sample: ") + e.what());
    return Stop{ResultCode::kStorageError, e.what()};
  }
  const std::lock_guard lock(mutex_);
  registers_.sample_count = static_cast<std::uint16_t>(std::min<std::size_t>(capture_->size(),
                                                                             0xFFFF));
  suggestNextLocked(std::nullopt);
  publishLocked();
  out.detail = "sample " + std::to_string(capture_->size()) + " recorded, view RMS " +
               fixed(located.rms_px, 3) + " px";
  return std::nullopt;
}

LocateSpec Commissioning::boardSpec(const vision::CameraIntrinsics& camera,
                                    const std::string& camera_what, double max_rms_px) const {
  LocateSpec spec;
  spec.target = &config_->target;
  spec.object_points = &object_points_;
  spec.camera = &camera;
  spec.what = "calibration board";
  spec.camera_what = camera_what;
  spec.grab_timeout = pick_.grabTimeout();
  spec.max_rms_px = max_rms_px;
  return spec;
}

Commissioning::Step Commissioning::clear() {
  if (Step stop = requireConfig()) return stop;
  std::filesystem::path archived;
  try {
    archived = capture_->archive();
  } catch (const InputError& e) {
    warning(std::string("clear_samples: ") + e.what());
    return Stop{ResultCode::kStorageError, e.what()};
  }
  if (!archived.empty()) notice("capture set archived as " + archived.string());
  const std::lock_guard lock(mutex_);
  plan_failed_.clear();
  registers_.sample_count = 0;
  suggestNextLocked(std::nullopt);
  publishLocked();
  return std::nullopt;
}

Commissioning::Step Commissioning::solve() {
  if (Step stop = requireConfig()) return stop;
  const auto count = static_cast<int>(capture_->size());
  if (count < config_->min_samples) {
    return Stop{ResultCode::kTooFewSamples,
                "the capture set has " + std::to_string(count) +
                    " samples; commissioning.min_samples is " +
                    std::to_string(config_->min_samples)};
  }
  SolveJob job;
  job.dataset = capture_->directory();
  job.limits = config_->verdict;
  job.box_min = pick_.config().workspace.min_mm;
  job.box_max = pick_.config().workspace.max_mm;
  job.threads = config_->solver_threads;
  job.report_directory = reportDirectories(store_.directory()).pending;
  {
    const std::lock_guard lock(mutex_);
    solved_.reset();
    registers_.solve_state = SolveState::kRunning;
    clearSolveResultLocked();
    publishLocked();
  }
  notice("solve started on " + std::to_string(count) + " samples (" +
         capture_->directory().string() + ")");
  worker_->start(std::move(job));  // not under mutex_: start() may wait for on_done
  return std::nullopt;
}

// On the worker thread.
void Commissioning::onSolveDone() {
  std::optional<SolveOutcome> outcome = worker_->take();
  if (!outcome) return;
  const calibration::Judgement& j = outcome->judgement;
  const bool solved = outcome->error.empty() &&
                      outcome->solve.result.status == calibration::Status::kSuccess;
  std::string line = "solve done in " + fixed(outcome->seconds, 1) + " s: verdict " +
                     std::string(calibration::verdictName(j.verdict)) + " (" + j.reason + ")";
  {
    const std::lock_guard lock(mutex_);
    solved_.reset();
    if (solved) solved_ = outcome->solve.record;
    solved_verdict_ = j.verdict;
    registers_.solve_state = SolveState::kDone;
    registers_.solve_count = static_cast<std::uint16_t>(registers_.solve_count + 1);
    registers_.verdict = static_cast<std::uint16_t>(j.verdict);
    registers_.outliers = static_cast<std::uint16_t>(std::max(0, j.outliers));
    registers_.samples_used = static_cast<std::uint16_t>(std::max(0, j.used));
    registers_.rms_px = j.rms_px;
    registers_.sigma_mm = j.sigma_mm;
    registers_.sigma_deg = j.sigma_deg;
    registers_.predicted_error_mm = j.predicted_error_mm;
    const auto& covariance = outcome->solve.result.camera_covariance;
    const bool weak = j.verdict != calibration::Verdict::kOk && covariance.available;
    suggestNextLocked(weak ? std::optional(covariance) : std::nullopt);
    publishLocked();
  }
  if (!outcome->report_error.empty()) {
    warning("solve: the calibration report could not be written: " + outcome->report_error);
  } else if (outcome->report_written) {
    line += "; report in " + reportDirectories(store_.directory()).pending.string() + " (" +
            fixed(outcome->report_seconds, 1) + " s)";
  }
  if (j.verdict == calibration::Verdict::kOk) {
    notice(line + "; sigma " + fixed(j.sigma_mm, 3) + " mm " + fixed(j.sigma_deg, 4) +
           " deg, predicted pick error " + fixed(j.predicted_error_mm, 3) + " mm");
  } else {
    warning(line + "; " + std::string(calibration::verdictAdvice(j.verdict)));
  }
}

// While a solve runs the calib_* block shows none, so the previous solve's values cannot be
// read as the new one's.
void Commissioning::clearSolveResultLocked() {
  registers_.verdict = 0xFFFF;
  registers_.outliers = 0;
  registers_.samples_used = 0;
  registers_.rms_px = 0;
  registers_.sigma_mm = 0;
  registers_.sigma_deg = 0;
  registers_.predicted_error_mm = 0;
}

// A capture at the suggested pose failed: suggest another one from now on.
void Commissioning::skipSuggestionAt(const geometry::Transform& base_T_flange) {
  const std::lock_guard lock(mutex_);
  if (!registers_.next_pose_index) return;
  const std::size_t index = *registers_.next_pose_index;
  if (!nearPlanPose(index, base_T_flange)) return;
  plan_failed_.insert(index);
  suggestNextLocked(std::nullopt);
  publishLocked();
}

bool Commissioning::nearPlanPose(std::size_t index, const geometry::Transform& base_T_flange) const {
  const geometry::Transform& planned = plan_->poses[index].base_T_flange;
  return geometry::translationDistance(base_T_flange, planned) <= kPlanVisitedMm &&
         geometry::rotationAngleDeg(base_T_flange, planned) <= kPlanVisitedDeg;
}

// The next suggested capture: the best unvisited plan pose (calibration::suggestOrder).
void Commissioning::suggestNextLocked(
    const std::optional<calibration::LabelledCovariance>& covariance) {
  registers_.next_pose_index.reset();
  if (!plan_ || plan_->poses.empty() || !capture_) return;
  std::vector<calibration::PlannedPose> remaining;
  std::vector<std::size_t> plan_index;
  for (std::size_t i = 0; i < plan_->poses.size(); ++i) {
    bool visited = plan_failed_.count(i) > 0;
    for (const auto& pose : capture_->poses()) visited = visited || nearPlanPose(i, pose);
    if (visited) continue;
    remaining.push_back(plan_->poses[i]);
    plan_index.push_back(i);
  }
  if (remaining.empty()) return;
  const auto order = calibration::suggestOrder(remaining, capture_->poses(),
                                               config_->plan->base_T_camera, covariance);
  if (order.empty()) return;
  registers_.next_pose_index = static_cast<std::uint16_t>(plan_index[order.front()]);
  registers_.next_pose = remaining[order.front()].base_T_flange;
}

void Commissioning::publishLocked() {
  bank_.publishCommissioning(registers_);
}

void Commissioning::notice(const std::string& text) const {
  if (hooks_.notice) hooks_.notice(text);
}

void Commissioning::warning(const std::string& text) const {
  if (hooks_.warning) hooks_.warning(text);
}

}  // namespace pickcell::cell
