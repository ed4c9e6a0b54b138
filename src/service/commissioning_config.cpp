#include "service/commissioning_config.hpp"

#include <yaml-cpp/yaml.h>

#include "io/errors.hpp"
#include "service/daemon_config.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
using io::yaml_read::MapReader;
using io::yaml_read::numberText;


double positive(const MapReader& map, std::string_view key, double fallback, const char* unit) {
  const double v = map.optionalNumber(key).value_or(fallback);
  if (!(v > 0)) map.fail(key, "is " + numberText(v) + ", expected > 0 (" + unit + ")");
  return v;
}

// `name` (inline keys) or `name_file` (a file with the same keys): exactly one.
template <typename Parse, typename Load>
auto inlineOrFile(const MapReader& map, const fs::path& base, const std::string& name,
                  const std::string& what, Parse parse, Load load) {
  const std::string file_key = name + "_file";
  if (map.has(name) == map.has(file_key)) {
    map.fail(name, "give exactly one of '" + name + "' (" + what + ") or '" + file_key + "'");
  }
  if (map.has(name)) return parse(map.get(name), map.file(), map.path(name));
  try {
    return load(resolve(base, map.text(file_key)));
  } catch (const InputError& e) {
    map.fail(file_key, std::string("the file is not usable: ") + e.what());
  }
}

Eigen::Vector3d vector3(const MapReader& map, std::string_view key) {
  const std::vector<double> v = map.numbers(key, 3);
  return {v[0], v[1], v[2]};
}

calibration::PlanRequest parsePlan(const MapReader& map, const cell::CommissioningConfig& c,
                                   const cell::Workspace& workspace) {
  map.allowOnly({"base_T_camera", "flange_T_target", "reach", "count", "max_tilt_deg", "margin_px",
                 "seed"});
  calibration::PlanRequest plan;
  plan.camera = c.camera;
  plan.target = c.target;
  if (!map.has("base_T_camera")) map.fail("base_T_camera", "is missing (a rough camera pose)");
  if (!map.has("flange_T_target")) {
    map.fail("flange_T_target", "is missing (a rough pose of the board on the flange)");
  }
  plan.base_T_camera = io::yaml_read::readTransform(map.map("base_T_camera"));
  plan.flange_T_target = io::yaml_read::readTransform(map.map("flange_T_target"));
  plan.reach_min = workspace.min_mm;
  plan.reach_max = workspace.max_mm;
  if (map.has("reach")) {
    const MapReader reach = map.map("reach");
    reach.allowOnly({"min", "max"});
    if (reach.has("min")) plan.reach_min = vector3(reach, "min");
    if (reach.has("max")) plan.reach_max = vector3(reach, "max");
    if ((plan.reach_min.array() >= plan.reach_max.array()).any()) {
      reach.fail("max", "expected min < max on every axis");
    }
  }
  const int count = map.optionalInteger("count").value_or(plan.count);
  if (count < 1 || count > 1000) map.fail("count", "is " + std::to_string(count) + ", expected 1..1000");
  plan.count = count;
  plan.max_tilt_deg = map.optionalNumber("max_tilt_deg").value_or(plan.max_tilt_deg);
  if (!(plan.max_tilt_deg >= 1 && plan.max_tilt_deg <= 80)) {
    map.fail("max_tilt_deg", "is " + numberText(plan.max_tilt_deg) + ", expected 1..80 degrees");
  }
  plan.margin_px = map.optionalNumber("margin_px").value_or(plan.margin_px);
  if (!(plan.margin_px >= 0)) map.fail("margin_px", "expected >= 0 pixels (0: 5 % of the image)");
  plan.seed = static_cast<unsigned>(map.optionalInteger("seed").value_or(1));
  return plan;
}

void parseLimits(const MapReader& map, cell::CommissioningConfig& c) {
  const int min_samples = map.optionalInteger("min_samples").value_or(c.min_samples);
  if (min_samples < 3 || min_samples > 10000) {
    map.fail("min_samples", "is " + std::to_string(min_samples) + ", expected 3..10000");
  }
  c.min_samples = min_samples;
  c.drift_warning_mm = positive(map, "drift_warning_mm", c.drift_warning_mm, "mm");
  c.drift_warning_deg = positive(map, "drift_warning_deg", c.drift_warning_deg, "degrees");
  c.max_view_rms_px = positive(map, "max_view_rms_px", c.max_view_rms_px, "pixels");
  c.verdict.max_rms_px = positive(map, "max_rms_px", c.verdict.max_rms_px, "pixels");
  c.verdict.max_outlier_fraction =
      positive(map, "max_outlier_fraction", c.verdict.max_outlier_fraction, "a fraction");
  c.verdict.min_depth_spread_ratio =
      positive(map, "min_depth_spread_ratio", c.verdict.min_depth_spread_ratio, "a ratio");
  c.verdict.min_rotation_spread_deg =
      positive(map, "min_rotation_spread_deg", c.verdict.min_rotation_spread_deg, "degrees");
  const int threads = map.optionalInteger("solver_threads").value_or(c.solver_threads);
  if (threads < 0 || threads > 256) {
    map.fail("solver_threads", "is " + std::to_string(threads) + ", expected 0 (all cores)..256");
  }
  c.solver_threads = threads;
}

}  // namespace

cell::CommissioningConfig parseCommissioning(const MapReader& map, const fs::path& base_dir,
                                             int image_width, int image_height,
                                             const cell::Workspace& workspace) {
  map.allowOnly({"target", "target_file", "camera", "camera_file", "min_samples",
                 "drift_warning_mm", "drift_warning_deg", "max_view_rms_px", "max_rms_px",
                 "max_outlier_fraction", "min_depth_spread_ratio", "min_rotation_spread_deg",
                 "solver_threads", "plan"});
  cell::CommissioningConfig c;
  c.target = inlineOrFile(
      map, base_dir, "target", "the keys of target.yaml", vision::parseTarget,
      [](const fs::path& path) { return vision::loadTargetFile(path.string()); });
  c.camera = inlineOrFile(map, base_dir, "camera", "the keys of camera.yaml", vision::parseCamera,
                          [](const fs::path& path) { return vision::loadCameraFile(path); });
  if (image_width > 0 && (c.camera.width != image_width || c.camera.height != image_height)) {
    map.fail(map.has("camera") ? "camera" : "camera_file",
             "is for " + std::to_string(c.camera.width) + "x" + std::to_string(c.camera.height) +
                 " images, but the camera delivers " + std::to_string(image_width) + "x" +
                 std::to_string(image_height));
  }
  parseLimits(map, c);
  if (map.has("plan")) c.plan = parsePlan(map.map("plan"), c, workspace);
  return c;
}

void applyStateDirectory(DaemonConfig& config) {
  const cell::StateStore store(config.state_directory);
  if (const auto record = store.readActive()) {
    config.calibration = cell::cellCalibration(*record, store.activeFile().string());
    config.calibration_file = store.activeFile();
    config.calibration_source = cell::CalibrationSource::kStateDirectory;
  }
  for (const auto& [job_id, work_T_flange] : store.readGrasps()) {
    bool found = false;
    for (auto& job : config.jobs) {
      if (job.id != job_id) continue;
      job.work_T_flange = work_T_flange;
      found = true;
    }
    // A job removed from the configuration keeps no grasp; the daemon says so at start.
    (found ? config.taught_jobs : config.stale_grasps).push_back(job_id);
  }
}

}  // namespace pickcell::service
