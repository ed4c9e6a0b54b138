// Test fixtures for the pick cycle and the controller: a work target at a known pose in a known
// camera, rendered as a real image; a scripted, thread-safe FrameSource; a PLC that talks to a
// RegisterBank through plcWrite/plcRead only.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/pick_cycle.hpp"
#include "cell/register_bank.hpp"
#include "cell/register_map.hpp"
#include "geometry/pose_convention.hpp"
#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "sim/synth_cell.hpp"
#include "vision/target.hpp"

namespace pickcell::cell::celltest {

using geometry::degToRad;
using geometry::makeTransform;
using geometry::Transform;
using std::chrono::milliseconds;

/// synth's true lens scaled to another width (same field of view): image = (size) * scale.
inline vision::CameraIntrinsics scaledCamera(double scale) {
  vision::CameraIntrinsics c = sim::defaultTrueCamera();
  c.width = static_cast<int>(c.width * scale);
  c.height = static_cast<int>(c.height * scale);
  c.fx *= scale;
  c.fy *= scale;
  // Pixel centres at integers: the pixel-edge coordinate (c + 0.5) scales.
  c.cx = (c.cx + 0.5) * scale - 0.5;
  c.cy = (c.cy + 0.5) * scale - 0.5;
  return c;
}

inline Eigen::Vector3d boardCentre(const vision::TargetSpec& target) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  const auto points = vision::objectPoints(target);
  for (const auto& p : points) sum += p;
  return sum / static_cast<double>(points.size());
}

/// The truth of one scene: base_T_flange = base_T_camera * camera_T_work * work_T_flange.
struct Scene {
  vision::CameraIntrinsics camera;
  vision::TargetSpec target = sim::defaultTarget();
  Transform base_T_camera = sim::defaultBaseTCamera();
  Transform camera_T_work = Transform::Identity();
  Transform work_T_flange = Transform::Identity();
  Transform base_T_flange = Transform::Identity();  // expected setpoint
  std::shared_ptr<sim::PixelRayGrid> rays;

  /// The work target's pose in the camera: board centre at `depth_mm` on a slightly off-axis
  /// ray, tilted about the camera's x and y axes and turned about the board normal.
  static Transform workPose(double depth_mm, double tilt_x_deg, double tilt_y_deg, double turn_deg,
                            const vision::TargetSpec& target) {
    const geometry::Matrix3 r = geometry::rotX(degToRad(tilt_x_deg)) *
                                geometry::rotY(degToRad(tilt_y_deg)) *
                                geometry::rotZ(degToRad(turn_deg));
    const Eigen::Vector3d centre_in_camera(0.04 * depth_mm, -0.03 * depth_mm, depth_mm);
    return makeTransform(r, centre_in_camera - r * boardCentre(target));
  }

  /// A grasp whose flange origin is `standoff_mm` in front of the board centre and whose z axis
  /// is `tilt_deg` away from straight down (base -z), about the base x axis.
  Transform graspFor(const Transform& camera_T_work_pose, double standoff_mm,
                     double tilt_deg) const {
    const Transform base_T_work = base_T_camera * camera_T_work_pose;
    const Eigen::Vector3d origin =
        base_T_work * (boardCentre(target) + Eigen::Vector3d(0, 0, -standoff_mm));
    const geometry::Matrix3 down =
        geometry::rotX(degToRad(180 + tilt_deg)) * geometry::rotZ(degToRad(30));
    const Transform wanted_base_T_flange = makeTransform(down, origin);
    return base_T_work.inverse() * wanted_base_T_flange;
  }

  cv::Mat render(const Transform& pose, std::uint64_t seed) const {
    std::mt19937_64 rng(seed);
    return sim::renderTarget(*rays, target, pose, sim::RenderOptions{}, rng);
  }

  cv::Mat blank(std::uint64_t seed) const {
    cv::Mat image(camera.height, camera.width, CV_8UC1, cv::Scalar(128));
    cv::Mat noise(camera.height, camera.width, CV_8UC1);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0, 2);
    return image + noise;
  }
};

inline Scene makeScene(double scale) {
  Scene scene;
  scene.camera = scaledCamera(scale);
  scene.camera_T_work = Scene::workPose(800, 18, -12, 10, scene.target);
  scene.work_T_flange = scene.graspFor(scene.camera_T_work, 60, 8);
  scene.base_T_flange = scene.base_T_camera * scene.camera_T_work * scene.work_T_flange;
  scene.rays = std::make_shared<sim::PixelRayGrid>(scene.camera);
  return scene;
}

inline Frame okFrame(const cv::Mat& image) {
  Frame frame;
  frame.status = Frame::Status::kOk;
  frame.image = image;
  frame.timestamp = std::chrono::steady_clock::now();
  return frame;
}

inline Frame failedFrame(Frame::Status status, std::string message) {
  Frame frame;
  frame.status = status;
  frame.message = std::move(message);
  return frame;
}

/// Frames from a script: queued frames first, then the default one. hold() makes grab() block
/// (ignoring its timeout, like a hung driver) until release(). Thread-safe.
class ScriptedFrames : public FrameSource {
 public:
  ScriptedFrames(int width, int height) : width_(width), height_(height) {}
  ~ScriptedFrames() override { release(); }

  Frame grab(std::chrono::milliseconds /*timeout*/) override {
    std::unique_lock lock(mutex_);
    ++grabs_;
    changed_.notify_all();
    changed_.wait(lock, [this] { return !held_; });
    if (!queue_.empty()) {
      Frame frame = queue_.front();
      queue_.pop_front();
      return frame;
    }
    return default_;
  }
  int width() const override { return width_; }
  int height() const override { return height_; }
  std::string name() const override { return "scripted"; }

  void setDefault(Frame frame) {
    const std::lock_guard lock(mutex_);
    default_ = std::move(frame);
  }
  void push(Frame frame) {
    const std::lock_guard lock(mutex_);
    queue_.push_back(std::move(frame));
  }
  void hold() {
    const std::lock_guard lock(mutex_);
    held_ = true;
  }
  void release() {
    {
      const std::lock_guard lock(mutex_);
      held_ = false;
    }
    changed_.notify_all();
  }
  int grabs() const {
    const std::lock_guard lock(mutex_);
    return grabs_;
  }
  /// Waits until at least `count` grabs have started.
  bool waitForGrabs(int count, milliseconds timeout) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, timeout, [&] { return grabs_ >= count; });
  }

 private:
  int width_;
  int height_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Frame> queue_;
  Frame default_ = failedFrame(Frame::Status::kError, "no frame scripted");
  bool held_ = false;
  int grabs_ = 0;
};

inline PickCycleConfig cycleConfig(const Scene& scene) {
  PickCycleConfig config;
  Job job;
  job.id = 3;
  job.name = "bracket";
  job.target = scene.target;
  job.work_T_flange = scene.work_T_flange;
  config.jobs.push_back(job);
  config.calibration = CellCalibration{};
  config.calibration->camera = scene.camera;
  config.calibration->base_T_camera = scene.base_T_camera;
  config.grab_timeout = milliseconds(500);
  return config;
}

/// A PLC that sees only holding registers, as over Modbus.
class Plc {
 public:
  explicit Plc(RegisterBank& bank) : bank_(bank) {}

  std::uint16_t read(std::uint16_t address) const {
    std::array<std::uint16_t, 1> word{};
    if (bank_.plcRead(address, 1, word) != ModbusException::kNone) return 0xDEAD;
    return word[0];
  }
  std::vector<std::uint16_t> resultBlock() const {
    std::vector<std::uint16_t> words(reg::kResultEnd - reg::kResultBase);
    bank_.plcRead(reg::kResultBase, static_cast<std::uint16_t>(words.size()), words);
    return words;
  }

  /// Writes command and job, then a new request_id (a separate write, as PLC programs do).
  std::uint16_t send(Command command, std::uint16_t job) {
    return send(static_cast<std::uint16_t>(command), job);
  }
  std::uint16_t send(std::uint16_t command, std::uint16_t job) {
    const std::array<std::uint16_t, 2> request{command, job};
    bank_.plcWrite(reg::kCommand, request);
    const std::uint16_t id = next_id_++;
    const std::array<std::uint16_t, 1> id_word{id};
    bank_.plcWrite(reg::kRequestId, id_word);
    return id;
  }

  /// Polls until response_id == id; returns the result block read in the same FC03 read.
  std::optional<std::vector<std::uint16_t>> waitAnswer(std::uint16_t id, milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      auto block = resultBlock();
      if (block[0] == id) return block;
      std::this_thread::sleep_for(milliseconds(1));
    }
    return std::nullopt;
  }

  static ResultCode code(const std::vector<std::uint16_t>& block) {
    return static_cast<ResultCode>(block[reg::kResultCode - reg::kResultBase]);
  }

  /// The setpoint of a result block in the bank's encoding and convention.
  Transform setpoint(const std::vector<std::uint16_t>& block) const {
    const auto& options = bank_.options();
    const auto fields = poseFields(options.pose_convention);
    std::array<double, reg::kPoseValues> values{};
    for (int i = 0; i < reg::kPoseValues; ++i) {
      const std::size_t at = reg::kSetpoint - reg::kResultBase + 2 * static_cast<std::size_t>(i);
      values[static_cast<std::size_t>(i)] =
          decodeReal({block[at], block[at + 1]}, options.encoding, options.word_order,
                     scaledStep(fields[static_cast<std::size_t>(i)].unit));
    }
    return geometry::fromValues(options.pose_convention, values);
  }

  CellState state() const { return static_cast<CellState>(read(reg::kState)); }

 private:
  RegisterBank& bank_;
  std::uint16_t next_id_ = 1;
};

}  // namespace pickcell::cell::celltest
