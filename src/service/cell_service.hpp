// The wiring of pickcelld: camera -> FrameSource adapter -> PickCycle, the RegisterBank served by
// the Modbus server, and the CellController with its hooks into systemd and the log.
//
// Construction does all the setup that can fail (open the camera, bind the port, check the
// calibration against the camera) and throws; start() only starts threads. The object owns every
// component and destroys them in a safe order (controller before cycle and camera, server before
// bank).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "service/cycle_records.hpp"
#include "service/daemon_config.hpp"
#include "service/logging.hpp"
#include "service/notify.hpp"
#include "camera/camera.hpp"
#include "cell/cell_controller.hpp"
#include "cell/commissioning.hpp"
#include "cell/state_store.hpp"
#include "cell/pick_cycle.hpp"
#include "cell/register_bank.hpp"
#include "modbus/modbus_server.hpp"
#include "service/status_feed.hpp"

namespace pickcell::service {

/// Adapts a drivers/camera Camera to the cycle's FrameSource. Used from the cycle thread only.
class CameraFrameSource : public cell::FrameSource {
 public:
  /// `width`/`height`: the image size the camera is configured for (0 if only known after a
  /// grab); the camera's own info() wins once it knows.
  CameraFrameSource(camera::Camera& camera, int width, int height);

  cell::Frame grab(std::chrono::milliseconds timeout) override;
  int width() const override;
  int height() const override;
  std::string name() const override;
  void setFlangePose(const std::optional<geometry::Transform>& base_T_flange) override;

  /// Counter of the last successful frame (camera::GrabResult::frame_counter), 0 before one.
  std::uint64_t lastFrameCounter() const { return last_counter_; }
  /// What a simulated camera really showed in the last good frame; nullopt for real cameras.
  const std::optional<camera::SimulatedTruth>& lastSimulatedTruth() const { return last_truth_; }

 private:
  camera::Camera& camera_;
  int width_;
  int height_;
  std::uint64_t last_counter_ = 0;
  std::optional<camera::SimulatedTruth> last_truth_;
};

cell::Frame::Status toFrameStatus(camera::GrabStatus status);

/// Notices that a file changed on disk: another inode (replaced by a rename), another size or
/// modification time, or gone; one stat() per check. Used from one thread only.
class FileWatch {
 public:
  /// Watches `path` from its state now (an empty path watches nothing).
  void watch(const std::filesystem::path& path);
  const std::filesystem::path& path() const { return path_; }
  /// What changed since watch(), e.g. "was replaced (another file, 1234 -> 1240 bytes)", or
  /// nullopt. Each new state of the file is reported once.
  std::optional<std::string> check();

 private:
  struct Stamp {
    int error = 0;  ///< errno of stat(), 0 when the file was there
    std::uint64_t device = 0;
    std::uint64_t inode = 0;
    std::int64_t size = 0;
    std::int64_t mtime_ns = 0;
    bool operator==(const Stamp&) const = default;
  };
  static Stamp stampOf(const std::filesystem::path& path);

  std::filesystem::path path_;
  Stamp watched_;   // when watch() was called
  Stamp reported_;  // the last state reported (or watched_)
};

class CellService {
 public:
  static constexpr std::chrono::milliseconds kStopGrace{2000};
  /// How often the file of the calibration in service is checked for a change on disk.
  static constexpr std::chrono::milliseconds kCalibrationCheckInterval{1000};

  /// Opens the camera and binds the Modbus port. Throws pickcell::InputError (configuration:
  /// values, files, calibration vs camera), camera::CameraError (device not available) or
  /// drivers::ModbusServerError (port in use, bad address).
  CellService(const DaemonConfig& config, Logger& log, Notifier& notifier);
  ~CellService();
  CellService(const CellService&) = delete;
  CellService& operator=(const CellService&) = delete;

  /// Starts serving the PLC and the cycle loop. Send READY=1 after this returns.
  void start();
  /// Finishes the running cycle (its result is published), keeps answering reads until a
  /// client has read that result (at most kStopGrace; not at all with no client connected),
  /// then closes every connection. Idempotent.
  void stop();

  /// SIGHUP, from the main thread: `fresh` is the configuration on disk, loaded and validated.
  /// Logs each key that needs a restart (restartOnlyChanges; its running value stays) and hands
  /// the rest to the cycle thread, which applies it at once between two cycles, or refuses all
  /// of it while a commissioning solve runs, and logs which. Returns at once; a reload still
  /// waiting for the running cycle to end is replaced.
  void reload(DaemonConfig fresh);

  std::uint16_t port() const { return server_->port(); }
  /// One line for the log (SIGUSR1): state, fault code, heartbeat, last response, Modbus
  /// clients and request counts.
  std::string statusLine() const;
  cell::RegisterBank& bank() { return *bank_; }
  cell::Commissioning& commissioning() { return *commissioning_; }
  /// The cycle records writer (dropped(): records_dropped); null when records.enabled is false.
  const CycleRecords* records() const { return records_.get(); }
  /// What the status page shows (README "Status page and metrics").
  StatusFeed& statusFeed() { return *status_feed_; }
  /// The status server's port; 0 when http.port is 0 or the port could not be had.
  std::uint16_t httpPort() const { return http_ ? http_->port() : 0; }

 private:
  void onCycleDone(const cell::CycleOutcome& outcome);
  // The cycle thread's work between two cycles: a pending reload, the calibration file check.
  void betweenCycles();
  void applyReload(DaemonConfig fresh);
  void keepCalibrationPresence(DaemonConfig& fresh);
  void takeLiveKeys(const DaemonConfig& fresh);
  std::filesystem::path activeCalibrationFile() const;
  void logSimulatedTruth(const cell::CycleOutcome& outcome, bool ok);
  void record(const cell::CycleOutcome& outcome);
  void logStartState();
  cell::ControllerHooks controllerHooks();

  // The configuration in service: its live keys change with a reload, on the cycle thread only;
  // the others (restartOnlyChanges) never change, so any thread may read them.
  DaemonConfig config_;
  Logger& log_;
  Notifier& notifier_;
  std::unique_ptr<camera::Camera> camera_;
  std::unique_ptr<CameraFrameSource> frames_;
  std::unique_ptr<cell::RegisterBank> bank_;
  std::unique_ptr<drivers::ModbusServer> server_;
  std::unique_ptr<cell::PickCycle> cycle_;
  std::unique_ptr<cell::StateStore> store_;
  std::unique_ptr<cell::Commissioning> commissioning_;  // the controller's request handler
  // Before the controller: its cycle thread submits records until it is stopped and destroyed.
  std::unique_ptr<CycleRecords> records_;
  std::unique_ptr<cell::CellController> controller_;
  bool stopped_ = false;
  std::mutex reload_mutex_;
  std::optional<DaemonConfig> pending_reload_;  // under reload_mutex_
  FileWatch calibration_watch_;                 // the cycle thread's
  std::chrono::steady_clock::time_point next_calibration_check_{};
  std::unique_ptr<StatusFeed> status_feed_;   // fed by the hooks, read by the status server
  std::unique_ptr<HttpStatusServer> http_;    // last: stopped and destroyed first
};

/// One log line for a finished request: ids, code, setpoint, times.
std::string describeOutcome(const cell::CycleOutcome& outcome, geometry::PoseConvention convention);

}  // namespace pickcell::service
