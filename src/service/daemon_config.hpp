// pickcelld's configuration: one YAML file, read into one validated struct at start-up.
//
// Every key has a default here (or is marked required); the full reference with meanings is in
// README.md, "Configuration". Validation is strict: an unknown key, a wrong type, a missing file
// or an impossible value throws pickcell::InputError naming the file, line and key path, and the
// service does not start (exit code kExitConfig).
//
// Transforms are written either as {x, y, z, roll, pitch, yaw} (xyz_mm_rpy_deg: mm, degrees,
// R = Rz(yaw) Ry(pitch) Rx(roll); the angles default to 0) or as {matrix: [16 numbers]}
// (row-major 4x4, translation in mm).
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "camera/camera_config.hpp"
#include "cell/commissioning.hpp"
#include "cell/pick_cycle.hpp"
#include "cell/register_map.hpp"
#include "cell/word_codec.hpp"
#include "geometry/pose_convention.hpp"
#include "geometry/transform.hpp"
#include "modbus/modbus_server.hpp"
#include "service/records_config.hpp"

namespace YAML {
class Node;
}

namespace pickcell::service {

/// Exit codes of pickcelld (also in README.md and the unit's RestartPreventExitStatus).
constexpr int kDaemonExitOk = 0;       ///< stopped by SIGTERM / SIGINT after a clean shutdown
constexpr int kDaemonExitFailure = 1;  ///< runtime failure: camera or port not available, crash
constexpr int kDaemonExitConfig = 2;   ///< usage or configuration error: fix the file, no restart

enum class LogLevel { kError = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

/// `modbus:` - the PLC interface.
struct ModbusSettings {
  std::string bind = "127.0.0.1";  ///< IPv4 address to listen on; 0.0.0.0 = every interface
  std::uint16_t port = 1502;       ///< 502 on a cell (needs CAP_NET_BIND_SERVICE); 0 = any free
  std::vector<std::string> allowed_clients;  ///< "a.b.c.d" or "a.b.c.d/n"; empty = any client
  int max_clients = 4;                       ///< 1..64 simultaneous connections
  int idle_timeout_ms = 60000;               ///< close connections without a request; 0 = never
  int frame_timeout_ms = 1000;               ///< a request must complete this soon; 0 = no limit
  int evict_idle_after_ms = 500;             ///< full: a newcomer replaces one idle this long
  cell::WordOrder float_word_order = cell::WordOrder::kAbcd;           ///< ABCD | CDAB
  cell::ValueEncoding value_encoding = cell::ValueEncoding::kFloat32;  ///< float32 | scaled_int32
  /// Convention of robot_* and setpoint_*: xyz_mm_rpy_deg | xyz_m_rotvec_rad | xyz_m_thetau.
  geometry::PoseConvention pose_convention = geometry::PoseConvention::kXyzMmRpyDeg;
  int heartbeat_period_ms = 100;  ///< 1..65535
};

/// `http:` - the read-only status web server (README "Status page and metrics").
struct HttpSettings {
  std::string bind = "127.0.0.1";  ///< IPv4 address to listen on; 0.0.0.0 = every interface
  std::uint16_t port = 8080;       ///< 0 = no status server
  std::vector<std::string> allowed_clients;  ///< "a.b.c.d" or "a.b.c.d/n"; empty = any client
};

/// `cycle:` - the pick cycle's limits.
struct CycleSettings {
  int grab_timeout_ms = 2000;            ///< 1..60000
  double max_reprojection_rms_px = 1.0;  ///< > 0; a worse PnP fit answers poor_detection
};

struct DaemonConfig {
  std::filesystem::path file;   ///< the configuration file read (absolute)
  camera::CameraConfig camera;  ///< `camera:` (required), see README.md, "Cameras"
  /// `calibration:` path of the file `pickcell calibrate` writes, relative to the configuration
  /// file's directory. Absent: no calibration, every pick answers calibration_missing. An
  /// accepted calibration in the state directory takes precedence (calibration_file is then
  /// that file).
  std::optional<std::filesystem::path> calibration_file;
  std::optional<cell::CellCalibration> calibration;  ///< read from calibration_file
  cell::CalibrationSource calibration_source = cell::CalibrationSource::kNone;
  /// `state_directory:` where commissioning keeps its files (the unit's StateDirectory); relative
  /// to the configuration file's directory. Commissioning and the cycle records write there.
  std::filesystem::path state_directory = "/var/lib/pickcell";
  /// `commissioning:` the board on the flange, the lens, limits, the pose plan; absent: the
  /// commissioning commands answer not_configured (accept, rollback and teach_grasp still work).
  std::optional<cell::CommissioningConfig> commissioning;
  std::vector<std::uint16_t> taught_jobs;   ///< jobs whose grasp comes from the state directory
  std::vector<std::uint16_t> stale_grasps;  ///< taught grasps of jobs no longer configured
  ModbusSettings modbus;
  HttpSettings http;
  std::vector<cell::Job> jobs;  ///< `jobs:` (required, at least one, unique ids)
  cell::Workspace workspace;    ///< `workspace:`
  CycleSettings cycle;
  LogLevel log_level = LogLevel::kInfo;  ///< `log.level`: error|warning|notice|info|debug
  /// `records:` the cycle records ring under state_directory/records (cycle_records.hpp).
  RecordsConfig records;
  /// `camera.sim.base_T_camera` when the sim camera is given in the base frame: where the
  /// simulated camera really is (the scene's truth, for the simulated PLC and the tests).
  std::optional<geometry::Transform> sim_base_T_camera;
  /// The YAML text of each key a running daemon keeps until a restart (restartOnlyChanges), by
  /// key path ("modbus.port", "camera.sim", ...); keys not written in the file are not listed.
  std::map<std::string, std::string> restart_keys;
};

/// Parses the configuration from a YAML document. Relative paths are resolved against `base_dir`.
/// Reads the calibration file and target files it names. Throws pickcell::InputError.
DaemonConfig parseDaemonConfig(const YAML::Node& root, const std::string& file,
                               const std::filesystem::path& base_dir);

/// Reads and validates a configuration file. Throws pickcell::InputError.
DaemonConfig loadDaemonConfig(const std::filesystem::path& path);

/// A path from the configuration: absolute as it is, else relative to `base` (its directory).
std::filesystem::path resolve(const std::filesystem::path& base, const std::string& text);

/// The image size the camera is configured for (sim, v4l2); {0, 0} when only a grab tells.
std::pair<int, int> configuredImageSize(const camera::CameraConfig& camera);

/// The pieces for the components.
cell::RegisterMapOptions registerMapOptions(const DaemonConfig& config);
drivers::ModbusServerConfig modbusServerConfig(const DaemonConfig& config);
cell::PickCycleConfig pickCycleConfig(const DaemonConfig& config);

/// Ground truth of a `sim` camera cell: the flange setpoint each simulated frame should produce,
/// base_T_camera * camera_T_target[k] * work_T_flange, for the job with `job_id`, one per sim
/// pose (in the order the camera shows them). base_T_camera is sim_base_T_camera, else the
/// calibration's. Empty when the camera is not `sim`, there is no such job or no base_T_camera.
std::vector<geometry::Transform> simulatedSetpoints(const DaemonConfig& config,
                                                    std::uint16_t job_id);

std::string_view logLevelName(LogLevel level);

/// The keys whose new value SIGHUP cannot apply to a running daemon, and that differ between
/// `running` and `fresh`: every key under camera (the device is open), modbus (the socket is
/// bound and the PLC reads the register format) and commissioning (the capture set is open),
/// state_directory and cycle.grab_timeout_ms (the hang detection is sized by it). Each as
/// "modbus.port (1502 -> 1503)", or the bare key path for a section or a long value. Compared as
/// written (YAML text): a change inside a file such a key names is not seen.
std::vector<std::string> restartOnlyChanges(const DaemonConfig& running, const DaemonConfig& fresh);

}  // namespace pickcell::service
