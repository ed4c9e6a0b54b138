#include "sim/sim_scene.hpp"

#include <stdexcept>
#include <string>

#include "io/errors.hpp"

namespace pickcell::sim {
namespace {

void checkIntrinsics(const vision::CameraIntrinsics& k) {
  if (k.width <= 0 || k.height <= 0 || k.fx <= 0 || k.fy <= 0) {
    throw InputError("", 0, "sim.intrinsics",
                     "needs width, height, fx, fy > 0 (got " + std::to_string(k.width) + "x" +
                         std::to_string(k.height) + ", fx " + std::to_string(k.fx) + ")");
  }
}

void checkPoses(const std::vector<geometry::Transform>& camera_T_targets) {
  if (camera_T_targets.empty()) {
    throw InputError("", 0, "sim.camera_T_target", "no target pose given");
  }
  for (std::size_t i = 0; i < camera_T_targets.size(); ++i) {
    if (camera_T_targets[i].translation().z() <= 0) {
      throw InputError("", 0, "sim.camera_T_targets[" + std::to_string(i) + "]",
                       "target must be in front of the camera (z > 0 mm)");
    }
  }
}

// The checks in the order the sim camera has always made them, so the first problem is reported.
void checkConfig(const SimSceneConfig& config) {
  checkIntrinsics(config.intrinsics);
  if (config.target.pointCount() <= 0) {
    throw InputError("", 0, "sim.target", "target has no features (rows/cols missing)");
  }
  checkPoses(config.camera_T_targets);
  if (config.jitter.translation_mm < 0 || config.jitter.rotation_deg < 0) {
    throw InputError("", 0, "sim.jitter", "amplitudes must be >= 0");
  }
  if (config.target.type == vision::TargetType::kAprilTag) {
    throw InputError("", 0, "sim.target",
                     "apriltag targets cannot be rendered; use a circle grid or chessboard");
  }
}

}  // namespace

SimScene::SimScene(SimSceneConfig config) : config_(std::move(config)), rng_(config_.seed) {
  checkConfig(config_);
  try {
    rays_ = std::make_unique<PixelRayGrid>(config_.intrinsics);
  } catch (const std::invalid_argument& e) {
    throw InputError("", 0, "sim.camera", e.what());
  }
}

const geometry::Transform& SimScene::nextNominalPose() const {
  return config_.camera_T_targets[next_pose_ % config_.camera_T_targets.size()];
}

geometry::Transform SimScene::jittered(const geometry::Transform& nominal) {
  const SimJitter& jitter = config_.jitter;
  if (jitter.translation_mm <= 0 && jitter.rotation_deg <= 0) return nominal;
  // Drawn even for a zero amplitude so both axes keep the same random sequence per seed.
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const double dx = jitter.translation_mm * unit(rng_);
  const double dy = jitter.translation_mm * unit(rng_);
  const double dyaw = geometry::degToRad(jitter.rotation_deg) * unit(rng_);
  const geometry::Transform nominal_T_target =
      geometry::makeTransform(geometry::rotZ(dyaw), geometry::Vector3(dx, dy, 0));
  return nominal * nominal_T_target;
}

SimFrame SimScene::next() {
  SimFrame frame;
  frame.pose_index = next_pose_ % config_.camera_T_targets.size();
  ++next_pose_;
  frame.camera_T_target = jittered(config_.camera_T_targets[frame.pose_index]);
  frame.image = renderTarget(*rays_, config_.target, frame.camera_T_target, config_.render, rng_);
  return frame;
}

}  // namespace pickcell::sim
