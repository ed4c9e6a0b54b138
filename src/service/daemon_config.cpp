#include "service/daemon_config.hpp"

#include <arpa/inet.h>

#include <cmath>
#include <set>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "calibration/calibration_file.hpp"
#include "cell/state_store.hpp"
#include "service/commissioning_config.hpp"
#include "service/records_config.hpp"
#include "cell/pick_chain.hpp"
#include "cell/workspace.hpp"
#include "io/errors.hpp"
#include "modbus/client_rule.hpp"
#include "vision/target.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
using io::yaml_read::MapReader;
using io::yaml_read::numberText;


int intIn(const MapReader& map, std::string_view key, int fallback, int lo, int hi) {
  const int v = map.optionalInteger(key).value_or(fallback);
  if (v < lo || v > hi) {
    map.fail(key, "is " + std::to_string(v) + ", expected " + std::to_string(lo) + ".." +
                      std::to_string(hi));
  }
  return v;
}

// A transform: {x, y, z, roll, pitch, yaw} or {matrix: [16]}; never both.
geometry::Transform parseTransform(const MapReader& parent, std::string_view key) {
  return io::yaml_read::readTransform(parent.map(key));
}

Eigen::Vector3d vector3(const MapReader& map, std::string_view key) {
  const std::vector<double> v = map.numbers(key, 3);
  return {v[0], v[1], v[2]};
}

bool validIpv4(const std::string& text) {
  in_addr addr{};
  return ::inet_pton(AF_INET, text.c_str(), &addr) == 1;
}

// `allowed_clients`: a list of "a.b.c.d" or "a.b.c.d/n" (modbus/client_rule.hpp's form).
std::vector<std::string> clientRules(const MapReader& map) {
  std::vector<std::string> rules;
  if (!map.has("allowed_clients")) return rules;
  const YAML::Node list = map.get("allowed_clients");
  if (!list.IsSequence()) {
    map.fail("allowed_clients", "expected a list of IPv4 addresses or a.b.c.d/n networks");
  }
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string key = map.path("allowed_clients") + "[" + std::to_string(i) + "]";
    const std::string text = io::yaml_read::toText(list[i], map.file(), key);
    std::string why;
    if (!drivers::parseClientRule(text, &why)) {
      throw InputError(map.file(), io::yaml_read::lineOf(list[i]), key,
                       "is '" + text + "': " + why +
                           "; expected an IPv4 address or a.b.c.d/n (n 0..32)");
    }
    rules.push_back(text);
  }
  return rules;
}

HttpSettings parseHttp(const MapReader& map) {
  map.allowOnly({"bind", "port", "allowed_clients"});
  HttpSettings h;
  h.bind = map.optionalText("bind").value_or(h.bind);
  if (!validIpv4(h.bind)) {
    map.fail("bind", "is '" + h.bind + "', expected an IPv4 address (e.g. 0.0.0.0 or 127.0.0.1)");
  }
  h.port = static_cast<std::uint16_t>(intIn(map, "port", h.port, 0, 65535));
  h.allowed_clients = clientRules(map);
  return h;
}

ModbusSettings parseModbus(const MapReader& map) {
  map.allowOnly({"bind", "port", "allowed_clients", "max_clients", "idle_timeout_ms",
                 "frame_timeout_ms", "evict_idle_after_ms", "float_word_order", "value_encoding", "pose_convention", "heartbeat_period_ms"});
  ModbusSettings m;
  m.bind = map.optionalText("bind").value_or(m.bind);
  if (!validIpv4(m.bind)) {
    map.fail("bind", "is '" + m.bind + "', expected an IPv4 address (e.g. 0.0.0.0 or 127.0.0.1)");
  }
  m.port = static_cast<std::uint16_t>(intIn(map, "port", m.port, 0, 65535));
  m.allowed_clients = clientRules(map);
  m.max_clients = intIn(map, "max_clients", m.max_clients, 1, 64);
  m.idle_timeout_ms = intIn(map, "idle_timeout_ms", m.idle_timeout_ms, 0, 86400000);
  m.frame_timeout_ms = intIn(map, "frame_timeout_ms", m.frame_timeout_ms, 0, 60000);
  m.evict_idle_after_ms = intIn(map, "evict_idle_after_ms", m.evict_idle_after_ms, 0, 86400000);
  const cell::RegisterMapOptions options = cell::parseRegisterMapOptions(map);
  m.float_word_order = options.word_order;
  m.value_encoding = options.encoding;
  m.pose_convention = options.pose_convention;
  m.heartbeat_period_ms = options.heartbeat_period_ms;
  return m;
}

cell::Job parseJob(const MapReader& map, const fs::path& base) {
  map.allowOnly({"id", "name", "target", "target_file", "work_T_flange"});
  cell::Job job;
  job.id = static_cast<std::uint16_t>(intIn(map, "id", 0, 0, 65535));
  if (!map.has("id")) map.fail("id", "is missing (the value the PLC writes to `job`, 0..65535)");
  job.name = map.optionalText("name").value_or("job " + std::to_string(job.id));
  if (map.has("target") == map.has("target_file")) {
    map.fail("target", "give exactly one of 'target' (the keys of target.yaml) or 'target_file'");
  }
  if (map.has("target")) {
    job.target = vision::parseTarget(map.get("target"), map.file(), map.path("target"));
  } else {
    const fs::path path = resolve(base, map.text("target_file"));
    try {
      job.target = vision::loadTargetFile(path.string());
    } catch (const InputError& e) {
      // Name the key that points at the file, keeping the file's own message.
      map.fail("target_file", std::string("the target file is not usable: ") + e.what());
    }
  }
  if (!map.has("work_T_flange")) {
    map.fail("work_T_flange", "is missing (the grasp: flange pose in the work target frame)");
  }
  job.work_T_flange = parseTransform(map, "work_T_flange");
  return job;
}

cell::Workspace parseWorkspace(const MapReader& map) {
  map.allowOnly({"min", "max", "max_tilt_deg", "tool_down"});
  cell::Workspace w;
  if (map.has("min")) w.min_mm = vector3(map, "min");
  if (map.has("max")) w.max_mm = vector3(map, "max");
  w.max_tilt_deg = map.optionalNumber("max_tilt_deg").value_or(w.max_tilt_deg);
  if (map.has("tool_down")) w.tool_down = vector3(map, "tool_down");
  // The cell's one set of rules; the message names the key at its line.
  if (const auto problem = cell::workspaceProblem(w)) map.fail(problem->field, problem->reason);
  w.tool_down.normalize();
  return w;
}

CycleSettings parseCycle(const MapReader& map) {
  map.allowOnly({"grab_timeout_ms", "max_reprojection_rms_px"});
  CycleSettings c;
  c.grab_timeout_ms = intIn(map, "grab_timeout_ms", c.grab_timeout_ms, 1, 60000);
  c.max_reprojection_rms_px =
      map.optionalNumber("max_reprojection_rms_px").value_or(c.max_reprojection_rms_px);
  if (c.max_reprojection_rms_px <= 0) {
    map.fail("max_reprojection_rms_px",
             "is " + numberText(c.max_reprojection_rms_px) + ", expected > 0 (pixels)");
  }
  return c;
}

LogLevel parseLog(const MapReader& map) {
  map.allowOnly({"level"});
  const std::string text = map.optionalText("level").value_or("info");
  for (LogLevel level : {LogLevel::kError, LogLevel::kWarning, LogLevel::kNotice, LogLevel::kInfo,
                         LogLevel::kDebug}) {
    if (logLevelName(level) == text) return level;
  }
  map.fail("level", "is '" + text + "', expected error, warning, notice, info or debug");
}

cell::CellCalibration readCalibration(const MapReader& map, const fs::path& path) {
  calibration::CalibrationRecord record;
  try {
    record = calibration::readCalibrationFile(path);
  } catch (const InputError& e) {
    // Keep the calibration file's own location, and say which config key pointed at it.
    throw InputError(map.file(), io::yaml_read::lineOf(map.get("calibration")), "calibration",
                     std::string("the calibration file is not usable: ") + e.what());
  }
  if (record.mount != calibration::Mount::kEyeToHand) {
    map.fail("calibration", "'" + path.string() +
                                "' is an eye_in_hand calibration; the cell needs eye_to_hand "
                                "(fixed camera, base_T_camera)");
  }
  return cell::cellCalibration(record, path.string());
}

// See restartOnlyChanges: the keys read once at start, as written.
std::map<std::string, std::string> restartKeyText(const YAML::Node& root) {
  std::map<std::string, std::string> text;
  const auto keep = [&text](const std::string& key, const YAML::Node& node) {
    if (node.IsDefined()) text[key] = YAML::Dump(node);
  };
  for (const char* section : {"camera", "modbus", "http", "commissioning", "records"}) {
    const YAML::Node node = root[section];
    if (!node.IsDefined()) continue;  // (Type() throws on an undefined node)
    if (!node.IsMap()) {
      keep(section, node);
      continue;
    }
    for (const auto& item : node) {
      keep(std::string(section) + "." + item.first.Scalar(), item.second);
    }
  }
  keep("state_directory", root["state_directory"]);
  const YAML::Node cycle = root["cycle"];
  if (cycle.IsDefined() && cycle.IsMap()) keep("cycle.grab_timeout_ms", cycle["grab_timeout_ms"]);
  return text;
}

// A key's value for a log line: a short scalar as it is, else nothing (the key is named alone).
std::string shortValue(const std::map<std::string, std::string>& keys, const std::string& key) {
  const auto it = keys.find(key);
  if (it == keys.end()) return "default";
  const bool short_scalar = it->second.size() <= 40 && it->second.find('\n') == std::string::npos;
  return short_scalar ? it->second : std::string();
}

}  // namespace

std::vector<std::string> restartOnlyChanges(const DaemonConfig& running,
                                            const DaemonConfig& fresh) {
  std::set<std::string> keys;
  for (const auto& [key, text] : running.restart_keys) keys.insert(key);
  for (const auto& [key, text] : fresh.restart_keys) keys.insert(key);
  std::vector<std::string> changed;
  for (const std::string& key : keys) {
    const auto before = running.restart_keys.find(key);
    const auto after = fresh.restart_keys.find(key);
    const bool had = before != running.restart_keys.end();
    const bool has = after != fresh.restart_keys.end();
    if (had && has && before->second == after->second) continue;
    const std::string from = shortValue(running.restart_keys, key);
    const std::string to = shortValue(fresh.restart_keys, key);
    changed.push_back(from.empty() || to.empty() ? key : key + " (" + from + " -> " + to + ")");
  }
  return changed;
}

std::pair<int, int> configuredImageSize(const camera::CameraConfig& camera) {
  if (camera.driver == camera::DriverKind::kSim) {
    return {camera.sim.intrinsics.width, camera.sim.intrinsics.height};
  }
  if (camera.driver == camera::DriverKind::kV4l2) return {camera.v4l2.width, camera.v4l2.height};
  return {0, 0};
}

fs::path resolve(const fs::path& base, const std::string& text) {
  const fs::path p(text);
  return p.is_absolute() || base.empty() ? p : base / p;
}

std::string_view logLevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kError:
      return "error";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kNotice:
      return "notice";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kDebug:
      return "debug";
  }
  return "info";
}

DaemonConfig parseDaemonConfig(const YAML::Node& root, const std::string& file,
                               const fs::path& base_dir) {
  const MapReader map(root, file, "");
  map.allowOnly({"camera", "calibration", "modbus", "http", "jobs", "workspace", "cycle", "log",
                 "state_directory", "commissioning", "records"});
  DaemonConfig config;
  config.file = file;
  config.restart_keys = restartKeyText(root);
  if (!map.has("camera"))
    map.fail("camera", "is missing (the camera section: driver and its keys)");
  config.camera = camera::parseCameraConfig(map.get("camera"), file, "camera", base_dir);
  if (config.camera.driver == camera::DriverKind::kSim) {
    const YAML::Node sim = map.get("camera")["sim"];
    if (sim.IsMap() && sim["base_T_camera"].IsDefined()) {
      config.sim_base_T_camera =
          parseTransform(MapReader(sim, file, "camera.sim"), "base_T_camera");
    }
  }
  if (map.has("calibration")) {
    config.calibration_file = resolve(base_dir, map.text("calibration"));
    config.calibration = readCalibration(map, *config.calibration_file);
    config.calibration_source = cell::CalibrationSource::kConfiguration;
  }
  if (map.has("state_directory")) {
    config.state_directory = resolve(base_dir, map.text("state_directory"));
  }
  if (map.has("modbus")) config.modbus = parseModbus(map.map("modbus"));
  if (map.has("http")) config.http = parseHttp(map.map("http"));

  if (!map.has("jobs")) map.fail("jobs", "is missing (a list of jobs: id, target, work_T_flange)");
  const YAML::Node jobs = map.get("jobs");
  if (!jobs.IsSequence() || jobs.size() == 0) {
    map.fail("jobs", "expected a non-empty list of jobs {id, name, target, work_T_flange}");
  }
  std::set<std::uint16_t> ids;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const MapReader job_map(jobs[i], file, "jobs[" + std::to_string(i) + "]");
    cell::Job job = parseJob(job_map, base_dir);
    if (!ids.insert(job.id).second) {
      job_map.fail("id", "is " + std::to_string(job.id) + ", which an earlier job already uses");
    }
    config.jobs.push_back(std::move(job));
  }
  if (map.has("workspace")) config.workspace = parseWorkspace(map.map("workspace"));
  if (map.has("cycle")) config.cycle = parseCycle(map.map("cycle"));
  if (map.has("log")) config.log_level = parseLog(map.map("log"));
  if (map.has("records")) config.records = parseRecordsConfig(map.get("records"), file, "records");
  const auto [width, height] = configuredImageSize(config.camera);
  if (map.has("commissioning")) {
    config.commissioning =
        parseCommissioning(map.map("commissioning"), base_dir, width, height, config.workspace);
  }
  applyStateDirectory(config);

  // The calibration must be of this camera's image size, or every pixel would be misread.
  if (config.calibration) {
    const auto& cam = config.calibration->camera;
    if (width > 0 && (width != cam.width || height != cam.height)) {
      if (config.calibration_source == cell::CalibrationSource::kStateDirectory) {
        throw InputError(config.calibration_file->string(), 0, "camera",
                         "the accepted calibration is for " + std::to_string(cam.width) + "x" +
                             std::to_string(cam.height) + " images, but the camera delivers " +
                             std::to_string(width) + "x" + std::to_string(height) +
                             "; roll back or remove it");
      }
      map.fail("calibration", "is for " + std::to_string(cam.width) + "x" +
                                  std::to_string(cam.height) + " images, but the camera delivers " +
                                  std::to_string(width) + "x" + std::to_string(height));
    }
  }
  return config;
}

DaemonConfig loadDaemonConfig(const fs::path& path) {
  std::error_code ec;
  const fs::path absolute = fs::absolute(path, ec);
  const fs::path file = ec ? path : absolute.lexically_normal();
  const YAML::Node root =
      io::yaml_read::loadFile(file.string(), "the pickcelld configuration (YAML)");
  return parseDaemonConfig(root, file.string(), file.parent_path());
}

cell::RegisterMapOptions registerMapOptions(const DaemonConfig& config) {
  cell::RegisterMapOptions o;
  o.encoding = config.modbus.value_encoding;
  o.word_order = config.modbus.float_word_order;
  o.pose_convention = config.modbus.pose_convention;
  o.heartbeat_period_ms = static_cast<std::uint16_t>(config.modbus.heartbeat_period_ms);
  return o;
}

drivers::ModbusServerConfig modbusServerConfig(const DaemonConfig& config) {
  drivers::ModbusServerConfig s;
  s.bind_address = config.modbus.bind;
  s.port = config.modbus.port;
  s.allowed_clients = config.modbus.allowed_clients;
  s.max_clients = config.modbus.max_clients;
  s.idle_timeout = std::chrono::milliseconds(config.modbus.idle_timeout_ms);
  s.frame_timeout = std::chrono::milliseconds(config.modbus.frame_timeout_ms);
  s.evict_idle_after = std::chrono::milliseconds(config.modbus.evict_idle_after_ms);
  s.float_word_order = config.modbus.float_word_order;
  s.value_encoding = config.modbus.value_encoding;
  return s;
}

cell::PickCycleConfig pickCycleConfig(const DaemonConfig& config) {
  cell::PickCycleConfig c;
  c.jobs = config.jobs;
  c.workspace = config.workspace;
  c.calibration = config.calibration;
  c.grab_timeout = std::chrono::milliseconds(config.cycle.grab_timeout_ms);
  c.max_reprojection_rms_px = config.cycle.max_reprojection_rms_px;
  return c;
}

std::vector<geometry::Transform> simulatedSetpoints(const DaemonConfig& config,
                                                    std::uint16_t job_id) {
  std::vector<geometry::Transform> truth;
  if (config.camera.driver != camera::DriverKind::kSim) return truth;
  const cell::Job* job = nullptr;
  for (const auto& j : config.jobs) {
    if (j.id == job_id) job = &j;
  }
  if (job == nullptr) return truth;
  std::optional<geometry::Transform> base_T_camera = config.sim_base_T_camera;
  if (!base_T_camera && config.calibration) base_T_camera = config.calibration->base_T_camera;
  if (!base_T_camera) return truth;
  for (const auto& camera_T_target : config.camera.sim.camera_T_targets) {
    truth.push_back(cell::flangeTarget(*base_T_camera, camera_T_target, job->work_T_flange));
  }
  return truth;
}

}  // namespace pickcell::service
