#include <fstream>
#include <optional>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "camera/camera.hpp"
#include "camera/camera_config.hpp"
#include "camera/reconnecting_camera.hpp"
#include "camera/sim_camera.hpp"
#include "io/errors.hpp"
#include "support/camera_fixtures.hpp"

namespace pickcell::camera {
namespace {

CameraConfig parse(const std::string& text) {
  return parseCameraConfig(YAML::Load(text), "camera.yaml", "camera", "/cell");
}

std::string errorOf(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* kSimYaml = R"(
driver: sim
sim:
  camera: {width: 512, height: 512, fx: 700, fy: 700, cx: 256.5, cy: 250, calibrated: false}
  target: {type: circles_asymmetric, rows: 4, cols: 5, spacing_mm: 20, diameter_mm: 10}
  base_T_camera: {x: 100, y: 0, z: 900, roll: 180}
  base_T_targets:
    - {x: 20, y: 30, z: 300}
    - {x: 40, y: 30, z: 300, yaw: 20}
  jitter: {translation_mm: 4, rotation_deg: 3}
  noise_sigma: 1.5
  seed: 11
)";

TEST(CameraConfig, DefaultsPerDriver) {
  const CameraConfig gige = parse("driver: gige");
  EXPECT_EQ(gige.driver, DriverKind::kGige);
  EXPECT_EQ(gige.gige.id, "");
  EXPECT_EQ(gige.gige.pixel_format, "Mono8");
  EXPECT_EQ(gige.gige.exposure_us, 10000);
  EXPECT_EQ(gige.gige.trigger, TriggerMode::kSoftware);
  EXPECT_EQ(gige.gige.packet_size, 0);
  EXPECT_EQ(gige.gige.buffer_count, 4);
  EXPECT_TRUE(gige.reconnect.enabled);
  EXPECT_EQ(gige.reconnect.initial_backoff_ms, 250);
  const CameraConfig v4l2 = parse("driver: v4l2");
  EXPECT_EQ(v4l2.v4l2.device, "/dev/video0");
  EXPECT_EQ(v4l2.v4l2.width, 640);
  const CameraConfig file = parse("driver: file\nfile: {path: images}");
  EXPECT_EQ(file.file.path, std::filesystem::path("/cell/images"));  // relative to the file
  EXPECT_TRUE(file.file.loop);
}

TEST(CameraConfig, GigeKeysAreRead) {
  const CameraConfig c = parse(R"(
driver: gige
gige: {id: "192.168.10.20", pixel_format: Mono16, exposure_us: 4000, trigger: free_run,
       packet_size: 1400, buffer_count: 6, frame_rate_hz: 30, features: "Gain=2",
       late_frame_wait_ms: 20}
reconnect: {initial_backoff_ms: 50, max_backoff_ms: 1000, multiplier: 3,
            timeouts_before_reconnect: 0, require_at_start: false}
)");
  EXPECT_EQ(c.gige.id, "192.168.10.20");
  EXPECT_EQ(c.gige.pixel_format, "Mono16");
  EXPECT_EQ(c.gige.exposure_us, 4000);
  EXPECT_EQ(c.gige.trigger, TriggerMode::kFreeRun);
  EXPECT_EQ(c.gige.packet_size, 1400);
  EXPECT_EQ(c.gige.buffer_count, 6);
  EXPECT_EQ(c.gige.features, "Gain=2");
  EXPECT_EQ(c.gige.late_frame_wait_ms, 20);
  EXPECT_EQ(c.reconnect.multiplier, 3);
  EXPECT_FALSE(c.reconnect.require_at_start);
}

TEST(CameraConfig, SimPosesFromBaseFramesAreComposedIntoTheCamera) {
  const CameraConfig c = parse(kSimYaml);
  ASSERT_EQ(c.sim.camera_T_targets.size(), 2u);
  const geometry::Transform base_T_camera = geometry::fromXyzMmRpyDeg({100, 0, 900, 180, 0, 0});
  const geometry::Transform base_T_target = geometry::fromXyzMmRpyDeg({40, 30, 300, 0, 0, 20});
  EXPECT_TRUE(c.sim.camera_T_targets[1].isApprox(base_T_camera.inverse() * base_T_target));
  // Camera looks down from z = 900 at a target at z = 300: 600 mm in front of it.
  EXPECT_NEAR(c.sim.camera_T_targets[0].translation().z(), 600, 1e-9);
  EXPECT_EQ(c.sim.jitter.translation_mm, 4);
  EXPECT_EQ(c.sim.render.noise_sigma, 1.5);
  EXPECT_EQ(c.sim.seed, 11u);
  EXPECT_EQ(c.sim.target.rows, 4);

  // The factory builds a working simulated camera from it.
  const std::unique_ptr<Camera> camera = makeCamera(c);
  const GrabResult r = camera->grab(std::chrono::milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(camera->info().driver, "sim");
  EXPECT_FALSE(camera->info().finite_sequence);  // a start-up probe grab loses nothing
  EXPECT_EQ(r.image.cols, 512);
}

TEST(CameraConfig, MistakesNameTheKeyAndWhatWasExpected) {
  EXPECT_NE(errorOf("driver: usb").find("expected file, sim, gige or v4l2"), std::string::npos);
  EXPECT_NE(errorOf("driver: gige\nv4l2: {device: /dev/video1}").find("v4l2"), std::string::npos);
  EXPECT_NE(errorOf("driver: gige\ngige: {exposure: 3}").find("camera.gige.exposure"),
            std::string::npos)
      << errorOf("driver: gige\ngige: {exposure: 3}");
  EXPECT_NE(errorOf("driver: gige\ngige: {trigger: hardware}").find("'software' or 'free_run'"),
            std::string::npos);
  EXPECT_NE(errorOf("driver: file").find("camera.file"), std::string::npos);
  EXPECT_NE(errorOf("driver: gige\nreconnect: {multiplier: 0.5}").find("multiplier"),
            std::string::npos);
  std::string sim_without_camera_pose = kSimYaml;
  sim_without_camera_pose.replace(
      sim_without_camera_pose.find("  base_T_camera"),
      std::string("  base_T_camera: {x: 100, y: 0, z: 900, roll: 180}\n").size(), "");
  EXPECT_NE(errorOf(sim_without_camera_pose).find("base_T_camera"), std::string::npos)
      << errorOf(sim_without_camera_pose);
}

// A sim section with a board on the flange; `flange` replaces the flange_target's keys.
std::string simWithFlange(const std::string& flange) {
  return R"(
driver: sim
sim:
  camera: {width: 512, height: 512, fx: 700, fy: 700, cx: 256.5, cy: 250, calibrated: false}
  target: {type: circles_asymmetric, rows: 4, cols: 5, spacing_mm: 20, diameter_mm: 10}
  camera_T_target: {x: -80, y: -30, z: 600, roll: 12}
  base_T_camera: {x: 100, y: 0, z: 900, roll: 180}
  flange_target:
)" + flange;
}

const char* kFlangeKeys = R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: {x: 10, y: -20, z: 100, yaw: 90}
    robot_noise: {mm: 0.05, deg: 0.01}
    gross_outliers: {every: 17, mm: 5, deg: 1}
    seed: 7
)";

TEST(CameraConfig, SimFlangeTargetKeysAreRead) {
  const CameraConfig c = parse(simWithFlange(kFlangeKeys));
  ASSERT_TRUE(c.sim.flange_target.has_value());
  const sim::SimFlangeTarget& flange = *c.sim.flange_target;
  EXPECT_EQ(flange.target.rows, 11);
  EXPECT_EQ(flange.target.diameter_mm, 12);
  EXPECT_TRUE(flange.flange_T_target.isApprox(geometry::fromXyzMmRpyDeg({10, -20, 100, 0, 0, 90})));
  EXPECT_EQ(flange.robot_noise.mm, 0.05);
  EXPECT_EQ(flange.robot_noise.deg, 0.01);
  EXPECT_EQ(flange.gross_outliers.every, 17);
  EXPECT_EQ(flange.gross_outliers.mm, 5);
  EXPECT_EQ(flange.gross_outliers.deg, 1);
  EXPECT_EQ(flange.seed, std::optional<std::uint64_t>(7));
  ASSERT_TRUE(c.sim.base_T_camera.has_value());
  EXPECT_TRUE(c.sim.base_T_camera->isApprox(geometry::fromXyzMmRpyDeg({100, 0, 900, 180, 0, 0})));
  ASSERT_EQ(c.sim.camera_T_targets.size(), 1u);  // the work pose as given, in the camera
  EXPECT_NEAR(c.sim.camera_T_targets[0].translation().x(), -80, 1e-9);

  // Defaults: a perfect robot, no outliers, the seed derived from the sim seed.
  const CameraConfig d = parse(simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: {x: 0, y: 0, z: 100}
)"));
  EXPECT_EQ(d.sim.flange_target->robot_noise.mm, 0);
  EXPECT_EQ(d.sim.flange_target->robot_noise.deg, 0);
  EXPECT_EQ(d.sim.flange_target->gross_outliers.every, 0);
  EXPECT_FALSE(d.sim.flange_target->seed.has_value());
  EXPECT_FALSE(parse(kSimYaml).sim.flange_target.has_value());
}

TEST(CameraConfig, SimFlangeTargetFileIsRelativeToTheConfigurationAndTheCameraShowsIt) {
  const auto dir = testing::freshTempDir("flange");
  std::ofstream(dir / "flange_board.yaml")
      << "type: circles_asymmetric\nrows: 11\ncols: 4\nspacing_mm: 20\ndiameter_mm: 12\n";
  std::ofstream(dir / "camera.yaml") << simWithFlange(
      "    target_file: flange_board.yaml\n    flange_T_target: {x: 0, y: 0, z: 100}\n");
  const CameraConfig c = loadCameraConfigFile(dir / "camera.yaml");
  ASSERT_TRUE(c.sim.flange_target.has_value());
  EXPECT_EQ(c.sim.flange_target->target.rows, 11);

  const std::unique_ptr<Camera> camera = makeCamera(c);
  // The flange 500 mm below the camera, its z axis (and the board's) pointing up at it.
  camera->setFlangePose(geometry::fromXyzMmRpyDeg({100, 0, 300, 0, 0, 0}));
  const GrabResult r = camera->grab(std::chrono::milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(r.simulated_truth->base_T_flange.has_value());
  EXPECT_NEAR(r.simulated_truth->camera_T_target.translation().z(), 500, 1e-9);
}

TEST(CameraConfig, SimFlangeTargetMistakesNameTheKey) {
  const std::string flange_keys = kFlangeKeys;
  std::string no_camera_pose = simWithFlange(flange_keys);
  no_camera_pose.erase(no_camera_pose.find("  base_T_camera"),
                       std::string("  base_T_camera: {x: 100, y: 0, z: 900, roll: 180}\n").size());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {no_camera_pose, "'camera.sim.base_T_camera'"},
      {simWithFlange(flange_keys + "    target_file: board.yaml\n"),
       "'camera.sim.flange_target.target'"},
      {simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: {x: 0, y: 0, z: 100}
    robot_noise: {mm: -0.05}
)"),
       "'camera.sim.flange_target.robot_noise.mm'"},
      {simWithFlange(flange_keys + "    colour: red\n"), "'camera.sim.flange_target.colour'"},
      {simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
)"),
       "'camera.sim.flange_target.flange_T_target'"},
      {simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: [0, 0, 100]
)"),
       "'camera.sim.flange_target.flange_T_target'"},
      {simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: {x: 0, y: 0, z: 100}
    gross_outliers: {every: 0, mm: 5}
)"),
       "'camera.sim.flange_target.gross_outliers.every'"},
      {simWithFlange(R"(
    target: {type: circles_asymmetric, rows: 11, cols: 4, spacing_mm: 20, diameter_mm: 12}
    flange_T_target: {x: 0, y: 0, z: 100}
    robot_noise: {mm: 0.05, sigma: 1}
)"),
       "'camera.sim.flange_target.robot_noise.sigma'"},
  };
  for (const auto& [yaml, key] : cases) {
    const std::string error = errorOf(yaml);
    EXPECT_NE(error.find(key), std::string::npos) << "expected " << key << " in: " << error;
  }
  // base_T_camera with camera_T_target but no flange target is still a mistake.
  std::string unused_camera_pose = simWithFlange("");
  unused_camera_pose.erase(unused_camera_pose.find("  flange_target:"));
  EXPECT_NE(errorOf(unused_camera_pose).find("is only used with"), std::string::npos)
      << errorOf(unused_camera_pose);
}

TEST(CameraConfig, LoadsAFileAndResolvesPathsAgainstIt) {
  const auto dir = testing::freshTempDir("config");
  std::ofstream(dir / "camera.yaml") << "driver: file\nfile: {path: replay, loop: false}\n";
  const CameraConfig c = loadCameraConfigFile(dir / "camera.yaml");
  EXPECT_EQ(c.file.path, dir / "replay");
  EXPECT_FALSE(c.file.loop);
  EXPECT_THROW(loadCameraConfigFile(dir / "absent.yaml"), InputError);
}

TEST(CameraConfig, GrabStatusNames) {
  EXPECT_EQ(grabStatusName(GrabStatus::kOk), "ok");
  EXPECT_EQ(grabStatusName(GrabStatus::kTimeout), "timeout");
  EXPECT_EQ(grabStatusName(GrabStatus::kDisconnected), "disconnected");
  EXPECT_EQ(grabStatusName(GrabStatus::kError), "error");
}

}  // namespace
}  // namespace pickcell::camera
