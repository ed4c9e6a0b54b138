// What limits a cell that admits no plan, in words an integrator can act on.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "calibration/pose_plan_internal.hpp"

namespace pickcell::calibration::plan_internal {
namespace {

std::string mm(double v) {
  return std::to_string(std::lround(v));
}

// Where the board alone (any allowed rotation, no reach limit) is usable along the optical axis.
DepthRange boardDepths(const Cell& cell) {
  Cell free = cell;
  free.box_min = Vector3d::Constant(-1e9);
  free.box_max = Vector3d::Constant(1e9);
  Random random(1);
  Counts counts{};
  return scanDepths(free, random, counts);
}

// Why tries failed, per Reject.
constexpr std::array<const char*, kRejectCount> kRejectText = {
    "",
    "the board was behind the camera",
    "the board left the image",
    "the board was too big for the image at that depth and angle",
    "the board was too small in the image",
    "the flange was outside the reach box",
    "the board was turned too far for the detector to read its point order",
    "the pose repeated an earlier one (the reach box is too small)"};

// The depths of the reach box points the camera sees (a 9 x 9 x 9 grid over the box), the view
// widened by the board's lever about the flange: where the board could be at all.
std::optional<std::pair<double, double>> seenBoxDepths(const Cell& cell) {
  const Transform camera_T_base = cell.base_T_camera.inverse();
  std::optional<std::pair<double, double>> seen;
  constexpr int kSteps = 8;
  for (int i = 0; i <= kSteps * kSteps * kSteps + kSteps * kSteps + kSteps; ++i) {
    const Eigen::Array3d s(i % (kSteps + 1), i / (kSteps + 1) % (kSteps + 1),
                           i / ((kSteps + 1) * (kSteps + 1)));
    const Vector3d base = cell.box_min.array() + (cell.box_max - cell.box_min).array() * s / kSteps;
    const Vector3d p = camera_T_base * base;
    if (p.z() < 1.0) continue;
    const Vector2d widen = Vector2d::Constant(leverMm(cell) / p.z());
    const Vector2d n = p.head<2>() / p.z();
    if ((n.array() < (cell.view_min - widen).array()).any() ||
        (n.array() > (cell.view_max + widen).array()).any()) {
      continue;
    }
    if (!seen) seen = std::pair{p.z(), p.z()};
    seen->first = std::min(seen->first, p.z());
    seen->second = std::max(seen->second, p.z());
  }
  return seen;
}

}  // namespace

std::optional<std::string> invalidRequest(const PlanRequest& r) {
  const auto& c = r.camera;
  if (r.count < 1 || r.count > 10000) {
    return "count is " + std::to_string(r.count) + ", expected 1..10000";
  }
  if (c.width < 16 || c.height < 16 || !(c.fx > 0) || !(c.fy > 0)) {
    return "the camera needs an image size (at least 16 x 16) and focal lengths > 0";
  }
  if (vision::objectPoints(r.target).size() < 2) return "the target has fewer than 2 points";
  if (!(r.max_tilt_deg > 0 && r.max_tilt_deg <= 80)) return "max tilt must be in (0, 80] deg";
  if (!(r.margin_px >= 0) || 2 * r.margin_px >= std::min(c.width, c.height)) {
    return "margin must be >= 0 px and leave some of the image free";
  }
  if (!r.base_T_camera.matrix().allFinite() || !r.flange_T_target.matrix().allFinite() ||
      !r.reach_min.allFinite() || !r.reach_max.allFinite()) {
    return "transforms and reach box must be finite";
  }
  for (int k = 0; k < 3; ++k) {
    if (r.reach_min[k] > r.reach_max[k]) {
      const char axis = static_cast<char>('x' + k);
      return std::string("the reach box's ") + axis + " min " + mm(r.reach_min[k]) +
             " mm is above its max " + mm(r.reach_max[k]) + " mm";
    }
  }
  return std::nullopt;
}

std::string noPoseMessage(const Cell& cell) {
  const DepthRange board = boardDepths(cell);
  const std::string margin = "(margin " + mm(cell.margin_px) + " px)";
  if (!board.found) {
    return "the board does not fit this camera at any depth: where its points fit inside the "
           "image " +
           margin +
           ", it is smaller than a quarter of the image or its points are "
           "closer than 8 px; use a board with fewer, larger features or a smaller margin";
  }
  const auto [box_near, box_far] = boxDepths(cell);
  const std::string box = "the flange reaches depths " + mm(box_near) + ".." + mm(box_far) +
                          " mm along the camera's optical axis";
  const std::string usable = "the board is usable at " + mm(board.lo) + ".." + mm(board.hi) + " mm";
  const double lever = leverMm(cell);
  if (box_far + lever <= 0) {
    return "the reach box is behind the camera (" + box + "): check base_T_camera";
  }
  const auto seen = seenBoxDepths(cell);
  if (!seen) {
    return "the reach box is outside the camera's view (" + box + "; " + usable +
           "): check base_T_camera, flange_T_target and the box";
  }
  const std::string seen_text = "the part of the reach box the camera sees lies at depths " +
                                mm(seen->first) + ".." + mm(seen->second) + " mm";
  if (seen->second + lever < board.lo) {
    return "the board is too big for the view at any reachable depth: " + seen_text +
           ", but the whole board fits in the image " + margin + " only beyond " + mm(board.lo) +
           " mm; move the box away from the camera or use a smaller board";
  }
  if (seen->first - lever > board.hi) {
    return "the reach box is too far from the camera: " + seen_text + ", but beyond " +
           mm(board.hi) +
           " mm the board is smaller than a quarter of the image; move the box "
           "closer or use a bigger board";
  }
  const std::string fix = seen->second < board.lo  ? "move it away from the camera"
                          : seen->first > board.hi ? "move it closer to the camera"
                                                   : "enlarge it";
  return "no flange position inside the reach box shows the whole board at a usable size (" +
         seen_text + "; " + usable +
         "): the box is too small or barely reaches the usable "
         "depths; " +
         fix;
}

std::string shortMessage(const Cell& cell, const PlanRequest& r, std::size_t found,
                         const Counts& counts) {
  const auto worst = std::max_element(counts.begin() + 1, counts.end()) - counts.begin();
  const auto [box_near, box_far] = boxDepths(cell);
  return "only " + std::to_string(found) + " of " + std::to_string(r.count) +
         " poses fit (the flange reaches depths " + mm(box_near) + ".." + mm(box_far) +
         " mm); most tries failed because " + kRejectText[static_cast<std::size_t>(worst)] +
         "; enlarge the reach box, allow more tilt or ask for fewer poses";
}

std::string narrowMessage(const Cell& cell, const DepthRange& range) {
  const DepthRange board = boardDepths(cell);
  const double mean = 0.5 * (range.lo + range.hi);
  const double slack = 0.05 * (board.hi - board.lo);
  const bool at_far = range.hi >= board.hi - slack && range.lo > board.lo + slack;
  const bool at_near = range.lo <= board.lo + slack && range.hi < board.hi - slack;
  const Vector3d axis = cell.base_T_camera.linear().col(2);
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "usable depths are only " << mm(range.lo) << ".." << mm(range.hi)
    << " mm, a spread of " << mm(std::floor(100 * (range.hi - range.lo) / mean))
    << " % of the mean depth (at least " << mm(100 * kMinDepthSpread)
    << " % needed: too little depth spread gave the research report its 14.1 mm error); ";
  const std::string usable =
      "the board is usable from " + mm(board.lo) + " to " + mm(board.hi) + " mm";
  if (!board.found || board.hi - board.lo < 2 * (range.hi - range.lo)) {
    s << "the board barely fits the view: use a smaller board or a wider lens";
  } else if (at_far) {
    s << "the reach box is too far from the camera (" << usable
      << ", beyond that it is smaller than a quarter of the image): move the box closer";
  } else if (at_near) {
    s << "the reach box is too close to the camera (" << usable
      << ", nearer it does not fit the image): move the box away from the camera";
  } else {
    s << "the reach box is too small along the camera's optical axis (base direction " << axis.x()
      << ", " << axis.y() << ", " << axis.z() << "; " << usable
      << "): extend it along that direction";
  }
  return s.str();
}

}  // namespace pickcell::calibration::plan_internal
