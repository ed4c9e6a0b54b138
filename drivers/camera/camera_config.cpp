#include "camera_config.hpp"

#include <yaml-cpp/yaml.h>

#include "file_camera.hpp"
#include "geometry/pose_convention.hpp"
#include "gige_camera.hpp"
#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "reconnecting_camera.hpp"
#include "sim_camera.hpp"
#include "v4l2_camera.hpp"

namespace pickcell::camera {
namespace {

using io::yaml_read::MapReader;

std::filesystem::path resolve(const std::filesystem::path& base, const std::string& text) {
  const std::filesystem::path p(text);
  return p.is_absolute() || base.empty() ? p : base / p;
}

geometry::Transform parsePose(const MapReader& parent, std::string_view key) {
  return io::yaml_read::readTransform(parent.map(key));
}

std::vector<geometry::Transform> parsePoseList(const MapReader& parent, std::string_view key) {
  const YAML::Node list = parent.get(key);
  if (!list.IsSequence() || list.size() == 0) {
    parent.fail(key, "expected a non-empty list of poses {x, y, z, roll, pitch, yaw}");
  }
  std::vector<geometry::Transform> poses;
  for (std::size_t i = 0; i < list.size(); ++i) {
    poses.push_back(io::yaml_read::readTransform(
        MapReader(list[i], parent.file(), parent.path(key) + "[" + std::to_string(i) + "]")));
  }
  return poses;
}

FileCameraConfig parseFile(const MapReader& map, const std::filesystem::path& base) {
  map.allowOnly({"path", "loop"});
  FileCameraConfig c;
  c.path = resolve(base, map.text("path"));
  c.loop = map.optionalFlag("loop").value_or(c.loop);
  return c;
}

vision::CameraIntrinsics parseSimLens(const MapReader& map, const std::filesystem::path& base) {
  if (map.has("camera") == map.has("camera_file")) {
    map.fail("camera", "give exactly one of 'camera' (camera.yaml keys) or 'camera_file'");
  }
  return map.has("camera") ? vision::parseCamera(map.get("camera"), map.file(), map.path("camera"))
                           : vision::loadCameraFile(resolve(base, map.text("camera_file")));
}

// `target` (inline target.yaml keys) or `target_file`, exactly one.
vision::TargetSpec parseTargetKeys(const MapReader& map, const std::filesystem::path& base) {
  if (map.has("target") == map.has("target_file")) {
    map.fail("target", "give exactly one of 'target' (target.yaml keys) or 'target_file'");
  }
  return map.has("target")
             ? vision::parseTarget(map.get("target"), map.file(), map.path("target"))
             : vision::loadTargetFile(resolve(base, map.text("target_file")).string());
}

// The work poses, in the camera; also base_T_camera, which the flange target needs too.
void parseSimPoses(const MapReader& map, SimCameraConfig* c) {
  const int camera_forms = int(map.has("camera_T_target")) + int(map.has("camera_T_targets"));
  const int base_forms = int(map.has("base_T_target")) + int(map.has("base_T_targets"));
  if (camera_forms + base_forms != 1) {
    map.fail("camera_T_target",
             "give exactly one of camera_T_target, camera_T_targets, base_T_target, "
             "base_T_targets");
  }
  if (base_forms > 0 && !map.has("base_T_camera")) {
    map.fail("base_T_camera", "is required with base_T_target(s)");
  }
  if (map.has("flange_target") && !map.has("base_T_camera")) {
    map.fail("base_T_camera", "is required with flange_target (the board is in the base frame)");
  }
  if (base_forms == 0 && !map.has("flange_target") && map.has("base_T_camera")) {
    map.fail("base_T_camera", "is only used with base_T_target(s) or flange_target");
  }
  if (map.has("base_T_camera")) c->base_T_camera = parsePose(map, "base_T_camera");
  if (map.has("camera_T_target")) c->camera_T_targets = {parsePose(map, "camera_T_target")};
  if (map.has("camera_T_targets")) c->camera_T_targets = parsePoseList(map, "camera_T_targets");
  if (base_forms > 0) {
    const geometry::Transform camera_T_base = c->base_T_camera->inverse();
    const std::vector<geometry::Transform> base_T_targets =
        map.has("base_T_target") ? std::vector{parsePose(map, "base_T_target")}
                                 : parsePoseList(map, "base_T_targets");
    for (const auto& base_T_target : base_T_targets) {
      c->camera_T_targets.push_back(camera_T_base * base_T_target);
    }
  }
}

// An optional number >= 0 (0 when absent).
double nonNegative(const MapReader& map, std::string_view key) {
  const double value = map.optionalNumber(key).value_or(0);
  if (value < 0) map.fail(key, "expected >= 0");
  return value;
}

std::optional<std::uint64_t> parseSeed(const MapReader& map) {
  const std::optional<int> seed = map.optionalInteger("seed");
  if (seed && *seed < 0) map.fail("seed", "expected >= 0");
  if (!seed) return std::nullopt;
  return static_cast<std::uint64_t>(*seed);
}

sim::SimFlangeTarget parseFlangeTarget(const MapReader& map, const std::filesystem::path& base) {
  map.allowOnly(
      {"target", "target_file", "flange_T_target", "robot_noise", "gross_outliers", "seed"});
  sim::SimFlangeTarget flange;
  flange.target = parseTargetKeys(map, base);
  flange.flange_T_target = parsePose(map, "flange_T_target");
  if (map.has("robot_noise")) {
    const MapReader noise = map.map("robot_noise");
    noise.allowOnly({"mm", "deg"});
    flange.robot_noise = {nonNegative(noise, "mm"), nonNegative(noise, "deg")};
  }
  if (map.has("gross_outliers")) {
    const MapReader outliers = map.map("gross_outliers");
    outliers.allowOnly({"every", "mm", "deg"});
    flange.gross_outliers.every = outliers.integer("every");
    if (flange.gross_outliers.every < 1) outliers.fail("every", "expected >= 1 (frames)");
    flange.gross_outliers.mm = nonNegative(outliers, "mm");
    flange.gross_outliers.deg = nonNegative(outliers, "deg");
    if (flange.gross_outliers.mm == 0 && flange.gross_outliers.deg == 0) {
      outliers.fail("mm", "give mm or deg > 0 (the size of the outliers)");
    }
  }
  flange.seed = parseSeed(map);
  return flange;
}

SimCameraConfig parseSim(const MapReader& map, const std::filesystem::path& base) {
  map.allowOnly({"camera", "camera_file", "target", "target_file", "camera_T_target",
                 "camera_T_targets", "base_T_camera", "base_T_target", "base_T_targets", "jitter",
                 "blur_sigma_px", "noise_sigma", "seed", "flange_target"});
  SimCameraConfig c;
  c.intrinsics = parseSimLens(map, base);
  c.target = parseTargetKeys(map, base);
  parseSimPoses(map, &c);
  if (map.has("jitter")) {
    const MapReader jitter = map.map("jitter");
    jitter.allowOnly({"translation_mm", "rotation_deg"});
    c.jitter = {nonNegative(jitter, "translation_mm"), nonNegative(jitter, "rotation_deg")};
  }
  c.render.blur_sigma_px = map.optionalNumber("blur_sigma_px").value_or(c.render.blur_sigma_px);
  c.render.noise_sigma = map.optionalNumber("noise_sigma").value_or(c.render.noise_sigma);
  if (c.render.blur_sigma_px < 0) map.fail("blur_sigma_px", "expected >= 0");
  if (c.render.noise_sigma < 0) map.fail("noise_sigma", "expected >= 0");
  c.seed = parseSeed(map).value_or(c.seed);
  if (map.has("flange_target")) c.flange_target = parseFlangeTarget(map.map("flange_target"), base);
  return c;
}

GigeCameraConfig parseGige(const MapReader& map) {
  map.allowOnly({"id", "pixel_format", "exposure_us", "trigger", "packet_size", "buffer_count",
                 "late_frame_wait_ms", "frame_rate_hz", "features", "enable_fake_interface"});
  GigeCameraConfig c;
  c.id = map.optionalText("id").value_or(c.id);
  c.pixel_format = map.optionalText("pixel_format").value_or(c.pixel_format);
  c.exposure_us = map.optionalNumber("exposure_us").value_or(c.exposure_us);
  const std::string trigger = map.optionalText("trigger").value_or("software");
  if (trigger == "software") {
    c.trigger = TriggerMode::kSoftware;
  } else if (trigger == "free_run") {
    c.trigger = TriggerMode::kFreeRun;
  } else {
    map.fail("trigger", "is '" + trigger + "', expected 'software' or 'free_run'");
  }
  c.packet_size = map.optionalInteger("packet_size").value_or(c.packet_size);
  if (c.packet_size != 0 && (c.packet_size < 576 || c.packet_size > 16384)) {
    map.fail("packet_size", "expected 0 (negotiate) or 576..16384 bytes");
  }
  c.buffer_count = map.optionalInteger("buffer_count").value_or(c.buffer_count);
  if (c.buffer_count < 1 || c.buffer_count > 64) map.fail("buffer_count", "expected 1..64");
  c.late_frame_wait_ms = map.optionalInteger("late_frame_wait_ms").value_or(c.late_frame_wait_ms);
  if (c.late_frame_wait_ms < 0) map.fail("late_frame_wait_ms", "expected >= 0");
  c.frame_rate_hz = map.optionalNumber("frame_rate_hz").value_or(c.frame_rate_hz);
  if (c.frame_rate_hz < 0) map.fail("frame_rate_hz", "expected >= 0 (0: leave as is)");
  c.features = map.optionalText("features").value_or(c.features);
  c.enable_fake_interface =
      map.optionalFlag("enable_fake_interface").value_or(c.enable_fake_interface);
  return c;
}

V4l2CameraConfig parseV4l2(const MapReader& map) {
  map.allowOnly({"device", "width", "height", "buffers", "input"});
  V4l2CameraConfig c;
  c.device = map.optionalText("device").value_or(c.device);
  c.width = map.optionalInteger("width").value_or(c.width);
  c.height = map.optionalInteger("height").value_or(c.height);
  c.buffers = map.optionalInteger("buffers").value_or(c.buffers);
  c.input = map.optionalInteger("input").value_or(c.input);
  if (c.width <= 0) map.fail("width", "expected > 0 pixels");
  if (c.height <= 0) map.fail("height", "expected > 0 pixels");
  if (c.buffers < 1 || c.buffers > 32) map.fail("buffers", "expected 1..32");
  if (c.input < 0) map.fail("input", "expected >= 0");
  return c;
}

ReconnectPolicy parseReconnect(const MapReader& map) {
  map.allowOnly({"enabled", "initial_backoff_ms", "multiplier", "max_backoff_ms",
                 "timeouts_before_reconnect", "require_at_start"});
  ReconnectPolicy p;
  p.enabled = map.optionalFlag("enabled").value_or(p.enabled);
  p.initial_backoff_ms = map.optionalInteger("initial_backoff_ms").value_or(p.initial_backoff_ms);
  p.multiplier = map.optionalNumber("multiplier").value_or(p.multiplier);
  p.max_backoff_ms = map.optionalInteger("max_backoff_ms").value_or(p.max_backoff_ms);
  p.timeouts_before_reconnect =
      map.optionalInteger("timeouts_before_reconnect").value_or(p.timeouts_before_reconnect);
  p.require_at_start = map.optionalFlag("require_at_start").value_or(p.require_at_start);
  if (p.initial_backoff_ms < 0) map.fail("initial_backoff_ms", "expected >= 0");
  if (p.multiplier < 1) map.fail("multiplier", "expected >= 1");
  if (p.max_backoff_ms < p.initial_backoff_ms) {
    map.fail("max_backoff_ms", "expected >= initial_backoff_ms");
  }
  if (p.timeouts_before_reconnect < 0) map.fail("timeouts_before_reconnect", "expected >= 0");
  return p;
}

}  // namespace

std::string_view driverName(DriverKind kind) {
  switch (kind) {
    case DriverKind::kFile:
      return "file";
    case DriverKind::kSim:
      return "sim";
    case DriverKind::kGige:
      return "gige";
    case DriverKind::kV4l2:
      return "v4l2";
  }
  return "sim";
}

std::optional<DriverKind> parseDriverKind(std::string_view name) {
  for (DriverKind kind :
       {DriverKind::kFile, DriverKind::kSim, DriverKind::kGige, DriverKind::kV4l2}) {
    if (driverName(kind) == name) return kind;
  }
  return std::nullopt;
}

CameraConfig parseCameraConfig(const YAML::Node& node, const std::string& file,
                               const std::string& key_prefix,
                               const std::filesystem::path& base_dir) {
  const MapReader map(node, file, key_prefix);
  const std::string name = map.text("driver");
  const std::optional<DriverKind> kind = parseDriverKind(name);
  if (!kind) map.fail("driver", "is '" + name + "', expected file, sim, gige or v4l2");
  CameraConfig config;
  config.driver = *kind;
  // Only the chosen driver's section: a section for another driver is most likely a mistake.
  map.allowOnly({"driver", driverName(*kind), "reconnect"});
  if (!map.has(driverName(*kind)) && (*kind == DriverKind::kFile || *kind == DriverKind::kSim)) {
    map.fail(driverName(*kind), "is required for driver '" + name + "'");
  }
  if (map.has(driverName(*kind))) {
    const MapReader section = map.map(driverName(*kind));
    switch (*kind) {
      case DriverKind::kFile:
        config.file = parseFile(section, base_dir);
        break;
      case DriverKind::kSim:
        config.sim = parseSim(section, base_dir);
        break;
      case DriverKind::kGige:
        config.gige = parseGige(section);
        break;
      case DriverKind::kV4l2:
        config.v4l2 = parseV4l2(section);
        break;
    }
  }
  if (map.has("reconnect")) config.reconnect = parseReconnect(map.map("reconnect"));
  return config;
}

CameraConfig loadCameraConfigFile(const std::filesystem::path& path) {
  const YAML::Node root = io::yaml_read::loadFile(
      path.string(), "the camera configuration (a pickcelld.yaml, or its camera: section alone)");
  // A camera mapping has no `camera` key: with one, this is a whole daemon configuration.
  if (root.IsMap() && root["camera"].IsDefined()) {
    return parseCameraConfig(root["camera"], path.string(), "camera", path.parent_path());
  }
  return parseCameraConfig(root, path.string(), "", path.parent_path());
}

std::unique_ptr<Camera> makeCamera(const CameraConfig& config) {
  switch (config.driver) {
    case DriverKind::kFile:
      return std::make_unique<FileCamera>(config.file);
    case DriverKind::kSim:
      return std::make_unique<SimCamera>(config.sim);
    case DriverKind::kGige:
      if (config.reconnect.enabled) {
        return std::make_unique<ReconnectingCamera>(
            [gige = config.gige] { return std::make_unique<GigeCamera>(gige); }, config.reconnect);
      }
      return std::make_unique<GigeCamera>(config.gige);
    case DriverKind::kV4l2:
      if (config.reconnect.enabled) {
        return std::make_unique<ReconnectingCamera>(
            [v4l2 = config.v4l2] { return std::make_unique<V4l2Camera>(v4l2); }, config.reconnect);
      }
      return std::make_unique<V4l2Camera>(config.v4l2);
  }
  throw InputError("", 0, "driver", "unknown camera driver");
}

}  // namespace pickcell::camera
