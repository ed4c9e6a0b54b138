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
#include <memory>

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

class CellService {
 public:
  static constexpr std::chrono::milliseconds kStopGrace{2000};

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

  std::uint16_t port() const { return server_->port(); }
  /// One line for the log (SIGUSR1): state, fault code, heartbeat, last response, Modbus
  /// clients and request counts.
  std::string statusLine() const;
  cell::RegisterBank& bank() { return *bank_; }
  cell::Commissioning& commissioning() { return *commissioning_; }

 private:
  void onCycleDone(const cell::CycleOutcome& outcome);
  void logSimulatedTruth(const cell::CycleOutcome& outcome, bool ok);
  void logStartState();
  cell::ControllerHooks controllerHooks();

  const DaemonConfig& config_;
  Logger& log_;
  Notifier& notifier_;
  std::unique_ptr<camera::Camera> camera_;
  std::unique_ptr<CameraFrameSource> frames_;
  std::unique_ptr<cell::RegisterBank> bank_;
  std::unique_ptr<drivers::ModbusServer> server_;
  std::unique_ptr<cell::PickCycle> cycle_;
  std::unique_ptr<cell::StateStore> store_;
  std::unique_ptr<cell::Commissioning> commissioning_;  // the controller's request handler
  std::unique_ptr<cell::CellController> controller_;
  bool stopped_ = false;
};

/// One log line for a finished request: ids, code, setpoint, times.
std::string describeOutcome(const cell::CycleOutcome& outcome, geometry::PoseConvention convention);

}  // namespace pickcell::service
