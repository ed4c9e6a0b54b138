// Internals of the pose planner shared by pose_plan.cpp (sampling) and pose_plan_limits.cpp
// (checking the request and saying what limits a cell that admits no plan). Not an interface.
#pragma once

#include <algorithm>
#include <array>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "calibration/pose_plan.hpp"

namespace pickcell::calibration::plan_internal {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::Transform;

constexpr double kMinNeighbourPx = 8.0;  // nearest points apart: circles ~3 px across still found
constexpr double kMaxTurnDeg = 60.0;
constexpr int kScanSteps = 48;
constexpr double kMinDepthSpread = 0.10;  // of the mean depth; below it the plan is refused

// Uniform numbers from a 64-bit Mersenne Twister by hand: std::uniform_real_distribution and
// std::shuffle are not specified bit for bit, and a seed must give the same plan everywhere.
class Random {
 public:
  explicit Random(unsigned seed) : rng_(seed) {}
  double unit() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  double range(double a, double b) { return a + (b - a) * unit(); }
  void shuffle(std::vector<int>& v) {
    for (std::size_t i = v.size(); i > 1; --i) {
      const auto j = static_cast<std::size_t>(unit() * static_cast<double>(i));
      std::swap(v[i - 1], v[std::min(j, i - 1)]);
    }
  }

 private:
  std::mt19937_64 rng_;
};

// kNoRoom: the board cannot fit at that depth and rotation wherever it is put.
enum Reject { kNone, kBehind, kOutside, kNoRoom, kSmall, kReach, kOrder, kRepeat, kRejectCount };
using Counts = std::array<long, kRejectCount>;

// Everything the checks need, computed once from the request.
struct Cell {
  vision::CameraIntrinsics camera;
  Transform base_T_camera;
  Transform target_T_flange;
  std::vector<Vector3d> points;  // target frame
  std::vector<std::pair<std::size_t, std::size_t>> neighbours;
  Vector3d centre;      // centre of the points' bounding box, target frame
  Vector2d board_size;  // bounding box of the points, mm
  double margin_px = 0;
  double min_extent_px = 0;
  Vector2d view_min, view_max;  // normalised (x/z, y/z) bounds of the image
  double max_radius = 0;        // normalised radius beyond which the lens model is not trusted
  double imaged_x_limit_deg = 180;
  double max_turn_deg = kMaxTurnDeg;
  double max_tilt_deg = 0;
  Vector3d box_min, box_max;
};

struct Attempt {
  double depth_mm = 0;
  double tilt_deg = 0;
  double direction_deg = 0;
  double turn_deg = 0;
};

struct DepthRange {
  bool found = false;
  double lo = 0, hi = 0;
};

/// One pose of the given angles at the given depth, checked; `random` null puts the board centre
/// in the middle of where it may be.
Reject tryPose(const Cell& cell, const Attempt& a, Random* random, PlannedPose* out);
/// Generous depth bounds from the board and the lens alone (mm).
std::pair<double, double> depthBounds(const Cell& cell);
/// Depths along the optical axis of the reach box's corners (flange origin, mm).
std::pair<double, double> boxDepths(const Cell& cell);
/// How far the board's centre can be from the flange origin (mm).
double leverMm(const Cell& cell);
/// The depths at which some allowed pose is usable (scan, then bisection at both ends).
DepthRange scanDepths(const Cell& cell, Random& random, Counts& counts);

/// Why a request cannot be planned at all (bad numbers), or nothing.
std::optional<std::string> invalidRequest(const PlanRequest& r);
/// Why no depth admits a pose: the board against the camera, or the box against the view.
std::string noPoseMessage(const Cell& cell);
/// Why fewer than the requested poses were found, from what made the tries fail.
std::string shortMessage(const Cell& cell, const PlanRequest& r, std::size_t found,
                         const Counts& counts);
/// Why a depth range too narrow for a plan is so narrow.
std::string narrowMessage(const Cell& cell, const DepthRange& range);

}  // namespace pickcell::calibration::plan_internal
