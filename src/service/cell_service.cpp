#include "service/cell_service.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <thread>

#include "calibration/handeye.hpp"
#include "cell/pick_chain.hpp"
#include "geometry/pose_convention.hpp"

namespace pickcell::service {
namespace {

// Where a calibration came from, for the log: when and by which pickcell it was computed.
std::string provenanceText(const cell::CellCalibration& c) {
  if (c.created.empty()) return ", created unknown (the file predates that field)";
  std::string text = ", created " + c.created;
  if (!c.pickcell_version.empty()) text += " by pickcell " + c.pickcell_version;
  if (!c.dataset_hash.empty()) text += ", dataset " + c.dataset_hash;
  return text;
}

// The page names record files without ".png" (README "Status page and metrics").
std::string withoutPng(std::string name) {
  if (name.size() > 4 && name.compare(name.size() - 4, 4, ".png") == 0) name.resize(name.size() - 4);
  return name;
}

RecordsStatus recordsStatus(const CycleRecords& records) {
  RecordsStatus status;
  status.dropped = records.dropped();
  const RecordRing::Recent recent = records.recent();
  if (recent.last_image != 0) {
    status.last_image = withoutPng(recordImageName(recent.last_image));
    status.last_overlay = withoutPng(recordOverlayName(recent.last_image));
  }
  for (const std::uint64_t id : recent.last_failures) {
    status.last_failures.push_back(withoutPng(recordOverlayName(id)));
  }
  return status;
}

std::string fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string poseText(const geometry::Transform& pose, geometry::PoseConvention convention) {
  const std::vector<double> values = geometry::toValues(convention, pose);
  const std::vector<std::string> names = geometry::columnNames(convention);
  std::string text;
  for (std::size_t i = 0; i < values.size(); ++i) {
    text += (i ? " " : "") + names[i] + "=" + fixed(values[i], 4);
  }
  return text;
}

bool isCommand(const cell::CycleOutcome& outcome, cell::Command command) {
  return outcome.result.command == static_cast<std::uint16_t>(command);
}

// What a reload does to the calibration in service, for its log line.
std::string calibrationChange(const std::optional<cell::CellCalibration>& before,
                              const std::optional<cell::CellCalibration>& after) {
  if (!after) return "no calibration";
  if (!before) return "calibration " + after->file;
  const double mm = geometry::translationDistance(before->base_T_camera, after->base_T_camera);
  const double deg = geometry::rotationAngleDeg(before->base_T_camera, after->base_T_camera);
  // Round-off of a file written and read back (an accept) is no change.
  const auto near = [](double x, double y) {
    return std::abs(x - y) <= 1e-9 * std::abs(x) + 1e-12;
  };
  const auto& a = before->camera;
  const auto& b = after->camera;
  bool same_lens = near(a.fx, b.fx) && near(a.fy, b.fy) && near(a.cx, b.cx) && near(a.cy, b.cy);
  for (std::size_t k = 0; k < a.distortion.size(); ++k) {
    same_lens = same_lens && near(a.distortion[k], b.distortion[k]);
  }
  if (mm < 1e-6 && deg < 1e-6 && same_lens && before->file == after->file) {
    return "calibration " + after->file + " unchanged";
  }
  return "calibration " + after->file + " replaced (base_T_camera moved " + fixed(mm, 3) + " mm " +
         fixed(deg, 4) + " deg" + (same_lens ? "" : ", other intrinsics") + ")";
}

StatusServerSettings statusServerSettings(const DaemonConfig& config) {
  StatusServerSettings settings;
  settings.bind = config.http.bind;
  settings.port = config.http.port;
  settings.allowed_clients = config.http.allowed_clients;
  settings.state_directory = config.state_directory;
  return settings;
}

}  // namespace

void FileWatch::watch(const std::filesystem::path& path) {
  path_ = path;
  watched_ = path.empty() ? Stamp{} : stampOf(path);
  reported_ = watched_;
}

FileWatch::Stamp FileWatch::stampOf(const std::filesystem::path& path) {
  struct stat st {};
  Stamp stamp;
  if (::stat(path.c_str(), &st) != 0) {
    stamp.error = errno != 0 ? errno : ENOENT;
    return stamp;
  }
  stamp.device = st.st_dev;
  stamp.inode = st.st_ino;
  stamp.size = st.st_size;
  stamp.mtime_ns = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  return stamp;
}

std::optional<std::string> FileWatch::check() {
  if (path_.empty()) return std::nullopt;
  const Stamp now = stampOf(path_);
  if (now == reported_) return std::nullopt;
  reported_ = now;
  if (now.error != 0) return "is gone (" + std::string(std::strerror(now.error)) + ")";
  if (watched_.error != 0) return "is back";
  const std::string sizes =
      std::to_string(watched_.size) + " -> " + std::to_string(now.size) + " bytes";
  if (now.device != watched_.device || now.inode != watched_.inode) {
    return "was replaced (another file, " + sizes + ")";
  }
  return "was rewritten (" + sizes + ", new modification time)";
}

cell::Frame::Status toFrameStatus(camera::GrabStatus status) {
  switch (status) {
    case camera::GrabStatus::kOk:
      return cell::Frame::Status::kOk;
    case camera::GrabStatus::kTimeout:
      return cell::Frame::Status::kTimeout;
    case camera::GrabStatus::kDisconnected:
      return cell::Frame::Status::kDisconnected;
    case camera::GrabStatus::kError:
      return cell::Frame::Status::kError;
  }
  return cell::Frame::Status::kError;
}

CameraFrameSource::CameraFrameSource(camera::Camera& camera, int width, int height)
    : camera_(camera), width_(width), height_(height) {}

cell::Frame CameraFrameSource::grab(std::chrono::milliseconds timeout) {
  camera::GrabResult r = camera_.grab(timeout);
  cell::Frame frame;
  frame.status = toFrameStatus(r.status);
  frame.message = std::move(r.message);
  frame.image = std::move(r.image);
  frame.timestamp = r.timestamp;
  if (r.ok()) {
    last_counter_ = r.frame_counter;
    last_truth_ = r.simulated_truth;
  }
  return frame;
}

int CameraFrameSource::width() const {
  const int w = camera_.info().width;
  return w > 0 ? w : width_;
}

int CameraFrameSource::height() const {
  const int h = camera_.info().height;
  return h > 0 ? h : height_;
}

void CameraFrameSource::setFlangePose(const std::optional<geometry::Transform>& base_T_flange) {
  camera_.setFlangePose(base_T_flange);
}

std::string CameraFrameSource::name() const {
  const camera::CameraInfo info = camera_.info();
  return info.device.empty() || info.device == info.driver ? info.driver
                                                           : info.driver + " " + info.device;
}

std::string describeOutcome(const cell::CycleOutcome& outcome,
                            geometry::PoseConvention convention) {
  const cell::CycleResult& r = outcome.result;
  const std::optional<cell::Command> command =
      r.command == 0 ? cell::Command::kNone : cell::knownCommand(r.command);
  std::string line = "request " + std::to_string(r.response_id) + " " +
                     (command ? std::string(cell::commandName(*command))
                              : "command " + std::to_string(r.command)) +
                     " job " + std::to_string(r.job) + ": " +
                     std::string(cell::resultCodeName(r.code));
  if (!outcome.published) {
    // A newer request_id arrived while this one ran: the PLC never saw this result.
    line += " dropped, never published (superseded by a newer request)";
  } else if (r.code == cell::ResultCode::kSuccess && r.carries_setpoint) {
    line += " setpoint " + poseText(r.base_T_flange, convention) + " rms " +
            fixed(r.reprojection_rms_px, 3) + " px";
  } else if (!outcome.detail.empty()) {
    line += " (" + outcome.detail + ")";
  }
  line += " cycle " + std::to_string(r.cycle_time_ms) + " ms (grab " + fixed(outcome.grab_ms, 1) +
          ", detect " + fixed(outcome.detect_ms, 1) + ", pnp " + fixed(outcome.pnp_ms, 1) + ")";
  return line;
}

CellService::CellService(const DaemonConfig& config, Logger& log, Notifier& notifier)
    : config_(config), log_(log), notifier_(notifier) {
  // Before any thread: Ceres (PnP in the cycle, the commissioning solve) must not log to stderr.
  calibration::quietSolverLog();
  log_.info("opening camera (driver " + std::string(camera::driverName(config.camera.driver)) +
            ")");
  camera_ = camera::makeCamera(config.camera);
  const camera::CameraInfo info = camera_->info();
  log_.info(
      "camera: " + info.driver + " '" + info.device + "'" +
      (info.model.empty() ? "" : " " + info.model) +
      (info.width > 0 ? " " + std::to_string(info.width) + "x" + std::to_string(info.height) : ""));
  const auto [width, height] = configuredImageSize(config.camera);
  frames_ = std::make_unique<CameraFrameSource>(*camera_, width, height);
  bank_ = std::make_unique<cell::RegisterBank>(registerMapOptions(config));
  cycle_ = std::make_unique<cell::PickCycle>(pickCycleConfig(config), *frames_);
  logStartState();
  store_ = std::make_unique<cell::StateStore>(config.state_directory);
  cell::CommissioningHooks commissioning_hooks;
  commissioning_hooks.notice = [this](const std::string& text) { log_.notice(text); };
  commissioning_hooks.warning = [this](const std::string& text) { log_.warning(text); };
  commissioning_ = std::make_unique<cell::Commissioning>(
      config.commissioning, *store_, *cycle_, *frames_, *bank_, config.calibration_source,
      std::move(commissioning_hooks));
  drivers::ModbusServerConfig server_config = modbusServerConfig(config);
  server_config.log = [this](const std::string& line) { log_.info("modbus: " + line); };
  server_ = std::make_unique<drivers::ModbusServer>(server_config, *bank_);
  status_feed_ =
      std::make_unique<StatusFeed>(*bank_, [this] { return server_->stats().clients_now; });
  status_feed_->setCalibration(config_.calibration, "");  // the file records no verdict
  if (config.records.enabled) {
    RecordsOptions records_options;
    records_options.directory = config.state_directory / "records";
    records_options.pose_convention = config.modbus.pose_convention;
    records_ = std::make_unique<CycleRecords>(config.records, std::move(records_options), log_);
    status_feed_->setRecordsSource([records = records_.get()] { return recordsStatus(*records); });
  }
  cell::ControllerOptions controller_options;
  controller_options.probe_camera_at_start = !info.finite_sequence;
  controller_ = std::make_unique<cell::CellController>(*bank_, *commissioning_, controllerHooks(),
                                                       controller_options);
  http_ = openStatusServer(statusServerSettings(config_), *status_feed_, log_);
  calibration_watch_.watch(activeCalibrationFile());
}

cell::ControllerHooks CellService::controllerHooks() {
  cell::ControllerHooks hooks;
  hooks.watchdog = [this] { notifier_.watchdog(); };
  hooks.status = [this](cell::CellState state, const std::string& text) {
    notifier_.status(text);
    status_feed_->onStatus(state, text);
    log_.log(state == cell::CellState::kFault ? LogLevel::kWarning : LogLevel::kNotice,
             "status: " + text);
  };
  hooks.cycle_done = [this](const cell::CycleOutcome& outcome) { onCycleDone(outcome); };
  hooks.between_cycles = [this] { betweenCycles(); };
  if (const auto timeout = notifier_.watchdogTimeout()) {
    // Ping at a quarter of the timeout: one late cycle-loop pass must not trip it.
    hooks.watchdog_interval =
        std::max(std::chrono::milliseconds(1),
                 std::chrono::duration_cast<std::chrono::milliseconds>(*timeout / 4));
  }
  return hooks;
}

// Where the calibration and the grasps come from, so the journal shows what is in service.
void CellService::logStartState() {
  if (!config_.calibration) {
    log_.warning("no calibration: picks answer calibration_missing until one is accepted");
  } else {
    const bool accepted = config_.calibration_source == cell::CalibrationSource::kStateDirectory;
    log_.notice(std::string(accepted ? "accepted calibration " : "calibration ") +
                config_.calibration_file->string() + provenanceText(*config_.calibration));
  }
  for (const std::uint16_t job : config_.taught_jobs) {
    log_.notice("job " + std::to_string(job) + ": taught grasp from " +
                (config_.state_directory / "grasps.yaml").string());
  }
  for (const std::uint16_t job : config_.stale_grasps) {
    log_.warning("grasps.yaml names job " + std::to_string(job) +
                 ", which is not configured; its grasp is ignored");
  }
  log_.info(config_.commissioning ? "commissioning: state directory " +
                                        config_.state_directory.string()
                                  : "commissioning: not configured (no commissioning section)");
}

CellService::~CellService() {
  stop();
}

void CellService::start() {
  server_->start();
  controller_->start();
  if (http_) {
    http_->start();
    log_.notice("status page on http://" + config_.http.bind + ":" + std::to_string(http_->port()) +
                "/");
  }
  log_.notice("serving Modbus/TCP on " + config_.modbus.bind + ":" + std::to_string(port()) + " (" +
              std::string(cell::valueEncodingName(config_.modbus.value_encoding)) + ", " +
              std::string(cell::wordOrderName(config_.modbus.float_word_order)) + ", " +
              std::string(geometry::conventionName(config_.modbus.pose_convention)) + ")");
}

void CellService::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (http_) http_->stop();  // no page reads while the cell shuts down
  // The cycle first, so its last result is published while the PLC can still read it, then
  // keep answering reads until a client has read it (or the grace period ends): a PLC polling
  // every few milliseconds must not lose the answer of the request it is waiting for.
  if (controller_) controller_->stop();
  if (server_ && bank_) {
    const auto deadline = std::chrono::steady_clock::now() + kStopGrace;
    while (bank_->resultUnread() && server_->stats().clients_now > 0 &&
           std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (bank_->resultUnread() && server_->stats().clients_now > 0) {
      log_.warning("stopping with the last result unread after " +
                   std::to_string(kStopGrace.count()) + " ms");
    }
  }
  if (server_) server_->stop();
}

std::string CellService::statusLine() const {
  const std::vector<std::uint16_t> words = bank_->snapshot();
  const auto state = static_cast<cell::CellState>(words[cell::reg::kState]);
  const auto fault = static_cast<cell::ResultCode>(words[cell::reg::kFaultCode]);
  const drivers::ModbusServerStats stats = server_->stats();
  return std::string(cell::cellStateName(state)) +
         (state == cell::CellState::kFault ? " (" + std::string(cell::resultCodeName(fault)) + ")"
                                           : std::string()) +
         ", heartbeat " + std::to_string(words[cell::reg::kHeartbeat]) + ", last response_id " +
         std::to_string(words[cell::reg::kResponseId]) + ", Modbus clients " +
         std::to_string(stats.clients_now) + " (" + std::to_string(stats.connections_accepted) +
         " accepted, " + std::to_string(stats.evicted) + " replaced), " +
         std::to_string(stats.requests) + " Modbus requests (" +
         std::to_string(stats.exceptions) + " exceptions)" +
         (records_ ? ", records " + std::to_string(records_->written()) + " written, " +
                         std::to_string(records_->dropped()) + " dropped, " +
                         std::to_string(records_->failed()) + " not written, " +
                         std::to_string(records_->imagesSkipped()) + " without their images"
                   : std::string(", records off"));
}

void CellService::onCycleDone(const cell::CycleOutcome& outcome) {
  const bool ok = outcome.result.code == cell::ResultCode::kSuccess;
  log_.cycle(cycleLogFields(outcome), ok ? LogLevel::kInfo : LogLevel::kWarning,
             describeOutcome(outcome, config_.modbus.pose_convention));
  logSimulatedTruth(outcome, ok);
  record(outcome);
  status_feed_->onCycleDone(outcome, cycle_->config().calibration,
                            commissioning_->registers().verdict);
  // accept and rollback write the active calibration file themselves (storage_error: perhaps
  // part of it): that is no change from outside, and the file in service may be another one.
  const auto code = outcome.result.code;
  if ((isCommand(outcome, cell::Command::kAccept) ||
       isCommand(outcome, cell::Command::kAcceptOverride) ||
       isCommand(outcome, cell::Command::kRollback)) &&
      (code == cell::ResultCode::kSuccess || code == cell::ResultCode::kStorageError)) {
    calibration_watch_.watch(activeCalibrationFile());
  }
}

// Hands the outcome to the records writer: plain values and the shared frame, never a wait for
// the disk (a full queue drops the record and counts it).
void CellService::record(const cell::CycleOutcome& outcome) {
  if (!records_) return;
  RecordInput input;
  input.outcome = outcome;
  input.view = outcome.view;
  input.time = std::chrono::system_clock::now();
  // The cycle thread is the one that changes the calibration (accept, rollback, a reload), and
  // cycle_done runs on it: no lock needed.
  if (const auto& calibration = cycle_->config().calibration) {
    input.calibration_id = calibrationId(*calibration);
  }
  records_->submit(std::move(input));
}

std::filesystem::path CellService::activeCalibrationFile() const {
  const auto& calibration = cycle_->config().calibration;
  return calibration ? std::filesystem::path(calibration->file) : std::filesystem::path();
}

void CellService::reload(DaemonConfig fresh) {
  for (const std::string& key : restartOnlyChanges(config_, fresh)) {
    log_.warning("SIGHUP: " + key + " changed: needs a restart, the running value stays");
  }
  const std::lock_guard lock(reload_mutex_);
  if (pending_reload_) log_.notice("SIGHUP: replaces the reload still waiting for a cycle to end");
  pending_reload_ = std::move(fresh);
}

void CellService::betweenCycles() {
  std::optional<DaemonConfig> fresh;
  {
    const std::lock_guard lock(reload_mutex_);
    fresh.swap(pending_reload_);
  }
  if (fresh) applyReload(std::move(*fresh));
  const auto now = std::chrono::steady_clock::now();
  if (now < next_calibration_check_) return;
  next_calibration_check_ = now + kCalibrationCheckInterval;
  if (const auto change = calibration_watch_.check()) {
    log_.warning("calibration file " + calibration_watch_.path().string() + " " + *change +
                 " on disk; not applied: the running calibration stays in service until SIGHUP "
                 "or a commissioning accept");
  }
}

// On the cycle thread, between two cycles: the pick cycle's configuration is replaced as a whole
// or not at all, so a cycle never sees half of a reload.
void CellService::applyReload(DaemonConfig fresh) {
  if (commissioning_->solving()) {
    log_.warning(
        "SIGHUP: refused, nothing changed: a commissioning solve is running (its accept "
        "must not meet another calibration); send SIGHUP again once solve_state reads "
        "done");
    return;
  }
  keepCalibrationPresence(fresh);
  const std::optional<cell::CellCalibration> before = cycle_->config().calibration;
  cell::PickCycleConfig next = pickCycleConfig(fresh);
  next.grab_timeout = cycle_->config().grab_timeout;  // needs a restart
  next.source = fresh.file.string();
  try {
    cycle_->reconfigure(std::move(next));
  } catch (const std::exception& e) {  // InputError, or anything else: the cycle thread goes on
    log_.error(std::string("SIGHUP: refused, the running configuration stays: ") + e.what());
    return;
  }
  commissioning_->setCalibrationSource(fresh.calibration_source);
  log_.setLevel(fresh.log_level);
  takeLiveKeys(fresh);
  status_feed_->reloadCalibration(cycle_->config().calibration);
  calibration_watch_.watch(activeCalibrationFile());
  log_.notice(
      "SIGHUP: applied between cycles: " + calibrationChange(before, cycle_->config().calibration) +
      "; " + std::to_string(config_.jobs.size()) + " job(s), workspace, " +
      "cycle.max_reprojection_rms_px " + fixed(config_.cycle.max_reprojection_rms_px, 3) +
      ", log.level " + std::string(logLevelName(config_.log_level)));
  for (const std::uint16_t job : config_.stale_grasps) {
    log_.warning("grasps.yaml names job " + std::to_string(job) +
                 ", which is not configured; its grasp is ignored");
  }
}

// A reload replaces a calibration; it neither removes the one in service (picks would stop) nor
// adds one to a cell in fault calibration_missing (the state registers could not follow: accept
// does that, or a restart).
void CellService::keepCalibrationPresence(DaemonConfig& fresh) {
  const auto& running = cycle_->config().calibration;
  if (running && !fresh.calibration) {
    log_.warning(
        "SIGHUP: calibration: the configuration on disk names none; needs a restart, "
        "the running one (" +
        running->file + ") stays");
    fresh.calibration = running;
    fresh.calibration_file = running->file;
    fresh.calibration_source = commissioning_->registers().source;
  } else if (!running && fresh.calibration) {
    log_.warning("SIGHUP: calibration " + fresh.calibration->file +
                 ": needs a restart (or a commissioning accept): the cell runs without one");
    fresh.calibration.reset();
    fresh.calibration_file.reset();
    fresh.calibration_source = cell::CalibrationSource::kNone;
  }
}

// The keys a reload changes (README, "Reloading: SIGHUP"); the others stay as started.
void CellService::takeLiveKeys(const DaemonConfig& fresh) {
  config_.calibration_file = fresh.calibration_file;
  config_.calibration = fresh.calibration;
  config_.calibration_source = fresh.calibration_source;
  config_.jobs = fresh.jobs;
  config_.taught_jobs = fresh.taught_jobs;
  config_.stale_grasps = fresh.stale_grasps;
  config_.workspace = fresh.workspace;
  config_.cycle.max_reprojection_rms_px = fresh.cycle.max_reprojection_rms_px;
  config_.log_level = fresh.log_level;
}

// On the simulated cell, say what the scene really was, so a log reader can compare.
void CellService::logSimulatedTruth(const cell::CycleOutcome& outcome, bool ok) {
  const auto& truth = frames_->lastSimulatedTruth();
  const std::optional<geometry::Transform> base_T_camera =
      config_.sim_base_T_camera
          ? config_.sim_base_T_camera
          : (config_.calibration ? std::optional(config_.calibration->base_T_camera)
                                 : std::nullopt);
  const bool pick = outcome.result.command == static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
  if (!ok || !pick || !truth || !base_T_camera) return;
  for (const auto& job : config_.jobs) {
    if (job.id != outcome.result.job) continue;
    const geometry::Transform base_T_flange =
        cell::flangeTarget(*base_T_camera, truth->camera_T_target, job.work_T_flange);
    log_.info("  sim truth (frame " + std::to_string(frames_->lastFrameCounter()) + ", pose " +
              std::to_string(truth->pose_index) +
              "): " + poseText(base_T_flange, config_.modbus.pose_convention) + "; error " +
              fixed(geometry::translationDistance(base_T_flange, outcome.result.base_T_flange), 4) +
              " mm " +
              fixed(geometry::rotationAngleDeg(base_T_flange, outcome.result.base_T_flange), 4) +
              " deg");
  }
}

}  // namespace pickcell::service
