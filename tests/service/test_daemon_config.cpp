// pickcelld's configuration: the shipped files load, defaults are what the README says, and every
// kind of mistake is refused with the key path.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <yaml-cpp/yaml.h>

#include "service/daemon_config.hpp"
#include "io/errors.hpp"
#include "geometry/pose_convention.hpp"
#include "support/daemon_configs.hpp"
#include "support/run_pickcell.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

const fs::path kConfigDir = fs::path(PICKCELL_SOURCE_DIR) / "config";

std::string minimalConfig() { return testing::minimalDaemonConfig(); }

std::string calibrationText(const std::string& mount, int width) {
  const std::string camera_key = mount == "eye_to_hand" ? "base_T_camera" : "flange_T_camera";
  const std::string target_key = mount == "eye_to_hand" ? "flange_T_target" : "base_T_target";
  return "format: pickcell-calibration-1\nmount: " + mount + "\n" + camera_key +
         ":\n  xyz_mm_rpy_deg: {x: 10, y: 20, z: 700, roll: 180, pitch: 0, yaw: 0}\n" + target_key +
         ":\n  xyz_mm_rpy_deg: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}\n" +
         "camera: {width: " + std::to_string(width) +
         ", height: 480, fx: 800, fy: 800, cx: 320, cy: 240, calibrated: true}\n";
}

// Loads `text` as dir/pickcelld.yaml; its state directory is dir/state unless it names one, so no
// test reads the machine's /var/lib/pickcell.
DaemonConfig loadText(const TempDir& dir, const std::string& text) {
  const bool has_state = text.find("state_directory:") != std::string::npos;
  dir.write("pickcelld.yaml", has_state ? text : text + "state_directory: state\n");
  return loadDaemonConfig(dir / "pickcelld.yaml");
}

// The shipped simulated cell with its state directory in `dir` (the shipped one is shared by
// whoever ran the demo, and an accepted calibration there takes precedence).
DaemonConfig loadShippedSimCell(const TempDir& dir) {
  for (const char* name : {"sim-calibration.yaml", "work-target.yaml", "flange-board.yaml"}) {
    fs::copy_file(kConfigDir / name, dir / name, fs::copy_options::overwrite_existing);
  }
  std::ifstream in(kConfigDir / "pickcelld.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return loadText(dir, std::regex_replace(text.str(), std::regex("state_directory: .*"),
                                          "state_directory: state"));
}

TEST(DaemonConfig, ShippedSimulatedCellLoadsAndIsConsistent) {
  TempDir dir;
  const DaemonConfig c = loadShippedSimCell(dir);
  EXPECT_EQ(c.calibration_source, cell::CalibrationSource::kConfiguration);
  ASSERT_TRUE(c.commissioning.has_value());
  ASSERT_TRUE(c.commissioning->plan.has_value());
  EXPECT_EQ(c.commissioning->plan->count, 60);
  EXPECT_EQ(c.state_directory, dir / "state");
  EXPECT_EQ(c.camera.driver, camera::DriverKind::kSim);
  ASSERT_TRUE(c.calibration.has_value());
  ASSERT_TRUE(c.sim_base_T_camera.has_value());
  // The simulated cell is perfectly calibrated: the calibration is where the sim camera is.
  EXPECT_LT(geometry::translationDistance(c.calibration->base_T_camera, *c.sim_base_T_camera),
            1e-9);
  EXPECT_LT(geometry::rotationAngleDeg(c.calibration->base_T_camera, *c.sim_base_T_camera), 1e-9);
  EXPECT_EQ(c.calibration->camera.width, c.camera.sim.intrinsics.width);
  EXPECT_EQ(c.calibration->camera.fx, c.camera.sim.intrinsics.fx);
  EXPECT_EQ(c.calibration->camera.distortion, c.camera.sim.intrinsics.distortion);
  ASSERT_EQ(c.jobs.size(), 2u);
  // Every simulated pose gives a setpoint inside the workspace with the tool pointing down.
  for (const auto& job : c.jobs) {
    const auto truth = simulatedSetpoints(c, job.id);
    ASSERT_EQ(truth.size(), c.camera.sim.camera_T_targets.size());
    for (const auto& base_T_flange : truth) {
      const Eigen::Vector3d p = base_T_flange.translation();
      EXPECT_TRUE((p.array() > c.workspace.min_mm.array()).all()) << p.transpose();
      EXPECT_TRUE((p.array() < c.workspace.max_mm.array()).all()) << p.transpose();
      const double tilt = geometry::radToDeg(std::acos(
          std::clamp(base_T_flange.linear().col(2).dot(c.workspace.tool_down), -1.0, 1.0)));
      EXPECT_LT(tilt, c.workspace.max_tilt_deg);
    }
  }
  EXPECT_TRUE(simulatedSetpoints(c, 99).empty());
}

TEST(DaemonConfig, RealCellExampleParses) {
  // The example names a calibration the integrator will produce; point it at an existing one.
  TempDir dir;
  std::string text = pickcell::testing::readFile(kConfigDir / "real-cell.example.yaml");
  text =
      std::regex_replace(text, std::regex("\ncalibration: .*\n"),
                         "\ncalibration: " + (kConfigDir / "sim-calibration.yaml").string() + "\n");
  fs::copy_file(kConfigDir / "work-target.yaml", dir / "work-target.yaml");
  const DaemonConfig c = loadText(dir, text);
  EXPECT_EQ(c.camera.driver, camera::DriverKind::kGige);
  EXPECT_EQ(c.modbus.port, 502);
  EXPECT_EQ(c.modbus.float_word_order, cell::WordOrder::kCdab);
  EXPECT_FALSE(c.modbus.allowed_clients.empty());
  EXPECT_EQ(modbusServerConfig(c).allowed_clients, c.modbus.allowed_clients);
}

TEST(DaemonConfig, DefaultsAreTheDocumentedOnes) {
  TempDir dir;
  const DaemonConfig c = loadText(dir, minimalConfig());
  EXPECT_EQ(c.modbus.bind, "127.0.0.1");
  EXPECT_EQ(c.modbus.port, 1502);
  EXPECT_TRUE(c.modbus.allowed_clients.empty());
  EXPECT_EQ(c.modbus.max_clients, 4);
  EXPECT_EQ(c.modbus.idle_timeout_ms, 60000);
  EXPECT_EQ(c.modbus.frame_timeout_ms, 1000);
  EXPECT_EQ(c.modbus.evict_idle_after_ms, 500);
  EXPECT_EQ(c.modbus.float_word_order, cell::WordOrder::kAbcd);
  EXPECT_EQ(c.modbus.value_encoding, cell::ValueEncoding::kFloat32);
  EXPECT_EQ(c.modbus.pose_convention, geometry::PoseConvention::kXyzMmRpyDeg);
  EXPECT_EQ(c.modbus.heartbeat_period_ms, 100);
  EXPECT_EQ(c.cycle.grab_timeout_ms, 2000);
  EXPECT_EQ(c.cycle.max_reprojection_rms_px, 1.0);
  EXPECT_FALSE(c.calibration_file.has_value());
  EXPECT_FALSE(c.calibration.has_value());
  EXPECT_EQ(c.workspace.max_tilt_deg, 60);
  EXPECT_EQ(c.workspace.tool_down, Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(c.log_level, LogLevel::kInfo);
  EXPECT_EQ(c.jobs[0].name, "job 1");
  const cell::PickCycleConfig cycle = pickCycleConfig(c);
  EXPECT_EQ(cycle.grab_timeout.count(), 2000);
  EXPECT_EQ(registerMapOptions(c).heartbeat_period_ms, 100);
}

TEST(DaemonConfig, ExplicitValuesAndTransformForms) {
  TempDir dir;
  dir.write("cal/calibration.yaml", calibrationText("eye_to_hand", 640));
  std::string text = minimalConfig();
  text = std::regex_replace(text, std::regex("work_T_flange: \\{x: 0, y: 0, z: -100\\}"),
                            "work_T_flange: {matrix: [0, -1, 0, 5, 1, 0, 0, 6, 0, 0, 1, -100, "
                            "0, 0, 0, 1]}");
  text += R"(  - id: 7
    name: second
    target_file: target.yaml
    work_T_flange: {x: 5, y: 6, z: -100, yaw: 90}
calibration: cal/calibration.yaml
modbus: {bind: 0.0.0.0, port: 502, allowed_clients: [192.168.10.5, 10.0.0.0/8], max_clients: 2,
         float_word_order: cdab, value_encoding: scaled_int32, pose_convention: xyz_m_rotvec_rad,
         heartbeat_period_ms: 250, idle_timeout_ms: 0, frame_timeout_ms: 250,
         evict_idle_after_ms: 0}
workspace: {min: [-1, -2, -3], max: [1, 2, 3], max_tilt_deg: 15, tool_down: [0, 0, -2]}
cycle: {grab_timeout_ms: 500, max_reprojection_rms_px: 0.5}
log: {level: debug}
)";
  dir.write("target.yaml", "type: chessboard\nrows: 6\ncols: 9\nspacing_mm: 20\n");
  const DaemonConfig c = loadText(dir, text);
  ASSERT_EQ(c.jobs.size(), 2u);
  EXPECT_EQ(c.jobs[1].id, 7);
  EXPECT_EQ(c.jobs[1].target.type, vision::TargetType::kChessboard);
  // The matrix and the xyz/rpy form describe the same grasp.
  EXPECT_LT(geometry::translationDistance(c.jobs[0].work_T_flange, c.jobs[1].work_T_flange), 1e-9);
  EXPECT_LT(geometry::rotationAngleDeg(c.jobs[0].work_T_flange, c.jobs[1].work_T_flange), 1e-9);
  ASSERT_TRUE(c.calibration.has_value());
  EXPECT_EQ(*c.calibration_file, dir / "cal/calibration.yaml");
  EXPECT_NEAR(c.calibration->base_T_camera.translation().z(), 700, 1e-9);
  EXPECT_EQ(c.modbus.port, 502);
  EXPECT_EQ(c.modbus.float_word_order, cell::WordOrder::kCdab);
  EXPECT_EQ(c.modbus.value_encoding, cell::ValueEncoding::kScaledInt32);
  EXPECT_EQ(c.modbus.pose_convention, geometry::PoseConvention::kXyzMRotvecRad);
  EXPECT_EQ(c.modbus.allowed_clients.size(), 2u);
  EXPECT_EQ(c.workspace.tool_down, Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(c.log_level, LogLevel::kDebug);
  const drivers::ModbusServerConfig server = modbusServerConfig(c);
  EXPECT_EQ(server.bind_address, "0.0.0.0");
  EXPECT_EQ(server.idle_timeout.count(), 0);
  EXPECT_EQ(server.frame_timeout.count(), 250);
  EXPECT_EQ(server.evict_idle_after.count(), 0);
  EXPECT_EQ(server.float_word_order, cell::WordOrder::kCdab);
}

struct BadCase {
  const char* name;
  const char* pattern;  // regex applied to minimalConfig() (empty: append `replacement`)
  const char* replacement;
  const char* key;     // expected key path in the message
  const char* reason;  // expected words of the reason
};

class DaemonConfigError : public ::testing::TestWithParam<BadCase> {};

TEST_P(DaemonConfigError, IsRefusedNamingTheKey) {
  const BadCase& bad = GetParam();
  TempDir dir;
  dir.write("eye_in_hand.yaml", calibrationText("eye_in_hand", 640));
  dir.write("wrong_size.yaml", calibrationText("eye_to_hand", 1280));
  std::string text = minimalConfig();
  if (std::string(bad.pattern).empty()) {
    text += bad.replacement;
  } else {
    const std::string edited = std::regex_replace(text, std::regex(bad.pattern), bad.replacement);
    ASSERT_NE(edited, text) << "the test's pattern did not match";
    text = edited;
  }
  try {
    loadText(dir, text);
    FAIL() << "accepted:\n" << text;
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("'" + std::string(bad.key) + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(bad.reason), std::string::npos) << message;
    EXPECT_NE(message.find("pickcelld.yaml"), std::string::npos) << message;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, DaemonConfigError,
    ::testing::Values(
        BadCase{"unknown_top_key", "", "colour: red\n", "colour", "not a known key"},
        BadCase{"unknown_nested_key", "", "modbus: {prot: 502}\n", "modbus.prot",
                "not a known key"},
        BadCase{"port_wrong_type", "", "modbus: {port: fast}\n", "modbus.port",
                "expected an integer"},
        BadCase{"port_out_of_range", "", "modbus: {port: 70000}\n", "modbus.port", "0..65535"},
        BadCase{"word_order", "", "modbus: {float_word_order: BADC}\n", "modbus.float_word_order",
                "expected ABCD or CDAB"},
        BadCase{"encoding", "", "modbus: {value_encoding: double}\n", "modbus.value_encoding",
                "float32 or scaled_int32"},
        BadCase{"seven_value_convention", "", "modbus: {pose_convention: xyz_mm_quat_wxyz}\n",
                "modbus.pose_convention", "6-value"},
        BadCase{"bind_not_ipv4", "", "modbus: {bind: localhost}\n", "modbus.bind", "IPv4 address"},
        BadCase{"client_prefix", "", "modbus: {allowed_clients: [10.0.0.0/33]}\n",
                "modbus.allowed_clients[0]", "a.b.c.d/n"},
        BadCase{"heartbeat_zero", "", "modbus: {heartbeat_period_ms: 0}\n",
                "modbus.heartbeat_period_ms", "1..65535"},
        BadCase{"calibration_missing_file", "", "calibration: nowhere.yaml\n", "calibration",
                "file not found"},
        BadCase{"calibration_eye_in_hand", "", "calibration: eye_in_hand.yaml\n", "calibration",
                "eye_in_hand"},
        BadCase{"calibration_other_camera", "", "calibration: wrong_size.yaml\n", "calibration",
                "1280x480"},
        BadCase{"camera_driver", "driver: sim", "driver: usb", "camera.driver", "expected file"},
        BadCase{"camera_missing", "camera:(.|\n)*jobs:", "jobs:", "camera", "is missing"},
        BadCase{"jobs_empty", "jobs:(.|\n)*", "jobs: []\n", "jobs", "non-empty list"},
        BadCase{"job_target_file_missing", "",
                "  - {id: 1, target_file: t.yaml, work_T_flange: {x: 0, y: 0, z: 0}}\n",
                "jobs[1].target_file", "file not found"},
        BadCase{"job_missing_grasp", "    work_T_flange: \\{x: 0, y: 0, z: -100\\}\n", "",
                "jobs[0].work_T_flange", "is missing"},
        BadCase{"job_id_range", "id: 1", "id: -4", "jobs[0].id", "0..65535"},
        BadCase{"grasp_not_rigid", "work_T_flange: \\{x: 0, y: 0, z: -100\\}",
                "work_T_flange: {matrix: [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}",
                "jobs[0].work_T_flange.matrix", "not a rigid transform"},
        BadCase{"grasp_unknown_key", "z: -100\\}", "z: -100, yaw_deg: 3}",
                "jobs[0].work_T_flange.yaw_deg", "not a known key"},
        BadCase{"workspace_box", "", "workspace: {min: [0, 0, 0], max: [1, -1, 1]}\n",
                "workspace.max", "greater than 'min'"},
        BadCase{"workspace_short_vector", "", "workspace: {min: [0, 0]}\n", "workspace.min",
                "3 numbers"},
        BadCase{"tilt_zero", "", "workspace: {max_tilt_deg: 0}\n", "workspace.max_tilt_deg",
                "0 < deg <= 180"},
        BadCase{"rms_zero", "", "cycle: {max_reprojection_rms_px: 0}\n",
                "cycle.max_reprojection_rms_px", "> 0"},
        BadCase{"grab_timeout", "", "cycle: {grab_timeout_ms: 0}\n", "cycle.grab_timeout_ms",
                "1..60000"},
        BadCase{"log_level", "", "log: {level: loud}\n", "log.level", "expected error"},
        BadCase{"commissioning_no_board", "", "commissioning: {camera: {width: 640}}\n",
                "commissioning.target", "exactly one"},
        BadCase{"commissioning_no_lens", "",
                "commissioning: {target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}}\n",
                "commissioning.camera", "exactly one"},
        BadCase{"commissioning_lens_size", "",
                "commissioning: {target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}, "
                "camera: {width: 1280, height: 480, fx: 800, fy: 800, cx: 640, cy: 240, calibrated: false}}\n",
                "commissioning.camera", "camera delivers 640x480"},
        BadCase{"commissioning_min_samples", "",
                "commissioning: {target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}, "
                "camera: {width: 640, height: 480, fx: 800, fy: 800, cx: 320, cy: 240, calibrated: false}, "
                "min_samples: 2}\n",
                "commissioning.min_samples", "3..10000"},
        BadCase{"commissioning_plan_camera", "",
                "commissioning: {target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}, "
                "camera: {width: 640, height: 480, fx: 800, fy: 800, cx: 320, cy: 240, calibrated: false}, "
                "plan: {flange_T_target: {x: 0}}}\n",
                "commissioning.plan.base_T_camera", "is missing"},
        BadCase{"commissioning_unknown_key", "",
                "commissioning: {target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}, "
                "camera: {width: 640, height: 480, fx: 800, fy: 800, cx: 320, cy: 240, calibrated: false}, "
                "drift_mm: 1}\n",
                "commissioning.drift_mm", "not a known key"}),
    [](const ::testing::TestParamInfo<BadCase>& param) { return std::string(param.param.name); });

TEST(DaemonConfig, DuplicateJobIdIsRefused) {
  TempDir dir;
  std::string text = minimalConfig();
  text +=
      "  - id: 1\n    target: {type: chessboard, rows: 6, cols: 9, spacing_mm: 20}\n"
      "    work_T_flange: {x: 0, y: 0, z: 0}\n";
  try {
    loadText(dir, text);
    FAIL() << "duplicate job id accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "jobs[1].id");
    EXPECT_NE(std::string(e.what()).find("already uses"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, MissingOrBrokenFileIsAnInputError) {
  TempDir dir;
  EXPECT_THROW(loadDaemonConfig(dir / "absent.yaml"), InputError);
  dir.write("broken.yaml", "camera: [unclosed\n");
  try {
    loadDaemonConfig(dir / "broken.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not valid YAML"), std::string::npos) << e.what();
  }
}

// An accepted calibration and taught grasps in the state directory win over the configuration;
// a grasp of a job that is no longer configured is set aside, not fatal.
TEST(DaemonConfig, StateDirectoryOverridesCalibrationAndGrasps) {
  TempDir dir;
  dir.write("config_calibration.yaml", calibrationText("eye_to_hand", 640));
  std::string accepted = calibrationText("eye_to_hand", 640);
  accepted = std::regex_replace(accepted, std::regex("x: 10, y: 20, z: 700"), "x: 11, y: 22, z: 701");
  fs::create_directories(dir / "state");
  dir.write("state/calibration.yaml", accepted);
  dir.write("state/grasps.yaml",
            "grasps:\n  - {job: 1, work_T_flange: {x: 1, y: 2, z: -90}}\n"
            "  - {job: 7, work_T_flange: {x: 0, y: 0, z: 0}}\n");
  const DaemonConfig c =
      loadText(dir, minimalConfig() + "calibration: config_calibration.yaml\n");
  ASSERT_TRUE(c.calibration.has_value());
  EXPECT_EQ(c.calibration_source, cell::CalibrationSource::kStateDirectory);
  EXPECT_NEAR(c.calibration->base_T_camera.translation().x(), 11, 1e-9);
  EXPECT_EQ(*c.calibration_file, dir / "state" / "calibration.yaml");
  EXPECT_NEAR(c.jobs[0].work_T_flange.translation().z(), -90, 1e-9);
  EXPECT_EQ(c.taught_jobs, std::vector<std::uint16_t>{1});
  EXPECT_EQ(c.stale_grasps, std::vector<std::uint16_t>{7});

  // A broken state file stops the start, naming it.
  dir.write("state/grasps.yaml", "grasps:\n  - {job: 1, work_T_flange: {x: 1, q: 2}}\n");
  try {
    loadText(dir, minimalConfig());
    FAIL() << "a broken grasps.yaml was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("grasps.yaml"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pickcell::service
