#include "sim_camera.hpp"

#include <stdexcept>

#include "io/errors.hpp"
#include "sim/render.hpp"

namespace pickcell::camera {

SimCamera::SimCamera(SimCameraConfig config) : config_(std::move(config)), rng_(config_.seed) {
  const auto& k = config_.intrinsics;
  if (k.width <= 0 || k.height <= 0 || k.fx <= 0 || k.fy <= 0) {
    throw InputError("", 0, "sim.intrinsics",
                     "needs width, height, fx, fy > 0 (got " + std::to_string(k.width) + "x" +
                         std::to_string(k.height) + ", fx " + std::to_string(k.fx) + ")");
  }
  if (config_.target.pointCount() <= 0) {
    throw InputError("", 0, "sim.target", "target has no features (rows/cols missing)");
  }
  if (config_.camera_T_targets.empty()) {
    throw InputError("", 0, "sim.camera_T_target", "no target pose given");
  }
  for (std::size_t i = 0; i < config_.camera_T_targets.size(); ++i) {
    if (config_.camera_T_targets[i].translation().z() <= 0) {
      throw InputError("", 0, "sim.camera_T_targets[" + std::to_string(i) + "]",
                       "target must be in front of the camera (z > 0 mm)");
    }
  }
  if (config_.jitter.translation_mm < 0 || config_.jitter.rotation_deg < 0) {
    throw InputError("", 0, "sim.jitter", "amplitudes must be >= 0");
  }
  if (config_.target.type == vision::TargetType::kAprilTag) {
    throw InputError("", 0, "sim.target",
                     "apriltag targets cannot be rendered; use a circle grid or chessboard");
  }
  try {
    rays_ = std::make_unique<sim::PixelRayGrid>(config_.intrinsics);
  } catch (const std::invalid_argument& e) {
    throw InputError("", 0, "sim.camera", e.what());
  }
}

const geometry::Transform& SimCamera::nextNominalPose() const {
  return config_.camera_T_targets[next_pose_ % config_.camera_T_targets.size()];
}

GrabResult SimCamera::grab(std::chrono::milliseconds /*timeout*/) {
  const std::size_t index = next_pose_ % config_.camera_T_targets.size();
  ++next_pose_;
  geometry::Transform camera_T_target = config_.camera_T_targets[index];
  const auto& jitter = config_.jitter;
  if (jitter.translation_mm > 0 || jitter.rotation_deg > 0) {
    // Drawn even for a zero amplitude so both axes keep the same random sequence per seed.
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    const double dx = jitter.translation_mm * unit(rng_);
    const double dy = jitter.translation_mm * unit(rng_);
    const double dyaw = geometry::degToRad(jitter.rotation_deg) * unit(rng_);
    const geometry::Transform nominal_T_target =
        geometry::makeTransform(geometry::rotZ(dyaw), geometry::Vector3(dx, dy, 0));
    camera_T_target = camera_T_target * nominal_T_target;
  }

  GrabResult result;
  try {
    result.image =
        sim::renderTarget(*rays_, config_.target, camera_T_target, config_.render, rng_);
  } catch (const std::exception& e) {
    result.status = GrabStatus::kError;
    result.message = std::string("sim render failed: ") + e.what();
    return result;
  }
  result.status = GrabStatus::kOk;
  result.timestamp = std::chrono::steady_clock::now();
  result.frame_counter = ++counter_;
  last_ = SimTruth{result.frame_counter, index, camera_T_target};
  return result;
}

CameraInfo SimCamera::info() const {
  return {"sim",   "sim", "pickcell renderer", config_.intrinsics.width, config_.intrinsics.height,
          "Mono8", 0};
}

}  // namespace pickcell::camera
