#include "sim/sim_scene.hpp"

#include <cmath>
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

void checkRenderable(const vision::TargetSpec& target, const std::string& key) {
  if (target.pointCount() <= 0) {
    throw InputError("", 0, key, "target has no features (rows/cols missing)");
  }
  if (target.type == vision::TargetType::kAprilTag) {
    throw InputError("", 0, key,
                     "apriltag targets cannot be rendered; use a circle grid or chessboard");
  }
}

bool nonNegative(double value) {
  return std::isfinite(value) && value >= 0;
}

void checkFlangeTarget(const SimSceneConfig& config) {
  if (!config.flange_target) return;
  const SimFlangeTarget& flange = *config.flange_target;
  if (!config.base_T_camera) {
    throw InputError("", 0, "sim.base_T_camera",
                     "is required with flange_target (the board is placed in the base frame)");
  }
  checkRenderable(flange.target, "sim.flange_target.target");
  if (!nonNegative(flange.robot_noise.mm) || !nonNegative(flange.robot_noise.deg)) {
    throw InputError("", 0, "sim.flange_target.robot_noise", "sigmas must be >= 0");
  }
  const SimGrossOutliers& outliers = flange.gross_outliers;
  if (outliers.every < 0 || !nonNegative(outliers.mm) || !nonNegative(outliers.deg)) {
    throw InputError("", 0, "sim.flange_target.gross_outliers", "every, mm and deg must be >= 0");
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
  checkRenderable(config.target, "sim.target");
  checkFlangeTarget(config);
}

// The flange frames' generator: their own seed, or one derived from the scene's (SplitMix64
// step) so that the two sequences differ.
std::uint64_t flangeSeed(const SimSceneConfig& config) {
  if (config.flange_target && config.flange_target->seed) return *config.flange_target->seed;
  std::uint64_t z = config.seed + 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// A unit vector in a uniformly random direction.
geometry::Vector3 randomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  geometry::Vector3 v;
  do {
    for (int i = 0; i < 3; ++i) v[i] = normal(rng);  // in turn: argument order is unspecified
  } while (v.norm() < 1e-12);
  return v.normalized();
}

}  // namespace

SimScene::SimScene(SimSceneConfig config)
    : config_(std::move(config)), rng_(config_.seed), flange_rng_(flangeSeed(config_)) {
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

geometry::Transform SimScene::robotError(std::size_t flange_frame) {
  const SimFlangeTarget& flange = *config_.flange_target;
  const SimGrossOutliers& outliers = flange.gross_outliers;
  if (outliers.every > 0 && (flange_frame + 1) % static_cast<std::size_t>(outliers.every) == 0) {
    const geometry::Vector3 translation = outliers.mm * randomDirection(flange_rng_);
    const geometry::Vector3 rotation =
        geometry::degToRad(outliers.deg) * randomDirection(flange_rng_);
    return geometry::makeTransform(geometry::fromRotationVector(rotation), translation);
  }
  const SimRobotNoise& noise = flange.robot_noise;
  if (noise.mm <= 0 && noise.deg <= 0) return geometry::Transform::Identity();
  // All six drawn even for a zero sigma so each axis keeps its random sequence per seed.
  std::normal_distribution<double> normal(0.0, 1.0);
  geometry::Vector3 translation;
  geometry::Vector3 rotation;
  for (int i = 0; i < 3; ++i) translation[i] = noise.mm * normal(flange_rng_);
  for (int i = 0; i < 3; ++i) rotation[i] = geometry::degToRad(noise.deg) * normal(flange_rng_);
  return geometry::makeTransform(geometry::fromRotationVector(rotation), translation);
}

SimFrame SimScene::nextFlange(const geometry::Transform& base_T_flange_recorded) {
  if (!config_.flange_target) {
    throw std::logic_error("sim scene: no flange_target configured, no board on the flange");
  }
  const SimFlangeTarget& flange = *config_.flange_target;
  SimFrame frame;
  frame.pose_index = flange_frames_++;
  const geometry::Transform base_T_flange = base_T_flange_recorded * robotError(frame.pose_index);
  frame.base_T_flange = base_T_flange;
  frame.camera_T_target = config_.base_T_camera->inverse() * base_T_flange * flange.flange_T_target;
  frame.image =
      renderTarget(*rays_, flange.target, frame.camera_T_target, config_.render, flange_rng_);
  return frame;
}

}  // namespace pickcell::sim
