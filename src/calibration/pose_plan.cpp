// planPoses(): stratified sampling of usable calibration views, checked by projecting the board.
#include "calibration/pose_plan.hpp"

#include "calibration/pose_plan_internal.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include <Eigen/Geometry>

namespace pickcell::calibration {
namespace plan_internal {
namespace {

using Eigen::Matrix3d;
using geometry::degToRad;
using geometry::radToDeg;

constexpr double kMinExtentFraction = 0.25;  // board's image extent / smaller image side
constexpr double kGoldenAngleDeg = 137.507764050037854;
constexpr int kScanAttempts = 120;
constexpr int kBisections = 8;
constexpr int kSlotAttempts = 300;
constexpr int kAttemptsPerLevel = 30;
constexpr double kMinSeparationMm = 5.0;  // poses closer than this and kMinSeparationDeg repeat
constexpr double kMinSeparationDeg = 2.0;

// Boards that look the same after a half (quarter) turn get their point order from how they
// appear (detector.hpp): x imaged within 70 (25) deg of image right; 5 deg kept for perspective.
double imagedXLimitDeg(const vision::TargetSpec& target) {
  using vision::TargetType;
  // Identified corners (tags, ChArUco markers) carry their orientation: any turn is fine.
  if (target.type == TargetType::kAprilTag || target.type == TargetType::kCharuco) return 180;
  if (target.type == TargetType::kCirclesAsymmetric) return target.rows % 2 == 1 ? 180 : 65;
  return target.rows == target.cols ? 20 : 65;
}

// Each point's nearest other point: the pairs whose image distance says whether the features
// are large enough to detect.
std::vector<std::pair<std::size_t, std::size_t>> nearestPairs(const std::vector<Vector3d>& p) {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t i = 0; i < p.size(); ++i) {
    std::size_t best = i;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < p.size(); ++j) {
      const double d = (p[i] - p[j]).squaredNorm();
      if (j != i && d < best_d) {
        best = j;
        best_d = d;
      }
    }
    if (best != i) pairs.emplace_back(i, best);
  }
  return pairs;
}

// The image border mapped through the inverse lens: where a board centre can possibly be.
void viewBounds(Cell& cell) {
  const auto& c = cell.camera;
  cell.view_min = Vector2d::Constant(std::numeric_limits<double>::infinity());
  cell.view_max = -cell.view_min;
  constexpr int kSteps = 16;
  for (int k = 0; k <= kSteps; ++k) {
    const double s = static_cast<double>(k) / kSteps;
    for (const Vector2d& px :
         {Vector2d(s * (c.width - 1), 0), Vector2d(s * (c.width - 1), c.height - 1),
          Vector2d(0, s * (c.height - 1)), Vector2d(c.width - 1, s * (c.height - 1))}) {
      const Vector2d n = vision::undistortPixel(c, px);
      cell.view_min = cell.view_min.cwiseMin(n);
      cell.view_max = cell.view_max.cwiseMax(n);
      cell.max_radius = std::max(cell.max_radius, 1.02 * n.norm());
    }
  }
}

Cell makeCell(const PlanRequest& r) {
  Cell cell;
  cell.camera = r.camera;
  cell.base_T_camera = r.base_T_camera;
  cell.target_T_flange = r.flange_T_target.inverse();
  cell.points = vision::objectPoints(r.target);
  cell.neighbours = nearestPairs(cell.points);
  Vector3d lo = cell.points.front();
  Vector3d hi = lo;
  for (const Vector3d& p : cell.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  cell.centre = 0.5 * (lo + hi);
  cell.board_size = (hi - lo).head<2>();
  const double side = std::min(r.camera.width, r.camera.height);
  cell.margin_px = r.margin_px > 0 ? r.margin_px : 0.05 * side;
  cell.min_extent_px = kMinExtentFraction * side;
  cell.imaged_x_limit_deg = imagedXLimitDeg(r.target);
  cell.max_turn_deg = std::min(kMaxTurnDeg, 0.8 * cell.imaged_x_limit_deg);
  cell.max_tilt_deg = r.max_tilt_deg;
  cell.box_min = r.reach_min;
  cell.box_max = r.reach_max;
  viewBounds(cell);
  return cell;
}

// The board at one pose: inside the image with the margin, large enough, readable point order.
Reject checkView(const Cell& cell, const Transform& camera_T_target) {
  const auto& cam = cell.camera;
  const double m = cell.margin_px;
  std::vector<Vector2d> pixels;
  pixels.reserve(cell.points.size());
  Vector2d lo = Vector2d::Constant(std::numeric_limits<double>::infinity());
  Vector2d hi = -lo;
  for (const Vector3d& p_target : cell.points) {
    const Vector3d p = camera_T_target * p_target;
    if (p.z() < 1.0) return kBehind;
    if (Vector2d(p.x() / p.z(), p.y() / p.z()).norm() > cell.max_radius) return kOutside;
    const Vector2d px = vision::project(cam, p);
    if (px.x() < m || px.y() < m || px.x() > cam.width - 1 - m || px.y() > cam.height - 1 - m) {
      return kOutside;
    }
    lo = lo.cwiseMin(px);
    hi = hi.cwiseMax(px);
    pixels.push_back(px);
  }
  if ((hi - lo).maxCoeff() < cell.min_extent_px) return kSmall;
  for (const auto& [i, j] : cell.neighbours) {
    if ((pixels[i] - pixels[j]).norm() < kMinNeighbourPx) return kSmall;
  }
  if (cell.imaged_x_limit_deg < 180) {
    const double step = 0.1 * std::max(cell.board_size.x(), 1.0);
    const Vector2d a = vision::project(cam, camera_T_target * cell.centre);
    const Vector2d b = vision::project(cam, camera_T_target * (cell.centre + Vector3d(step, 0, 0)));
    const double angle = radToDeg(std::atan2(b.y() - a.y(), b.x() - a.x()));
    if (std::abs(angle) > cell.imaged_x_limit_deg) return kOrder;
  }
  return kNone;
}

// camera_R_target: facing the camera (board x along image right, z along the optical axis),
// turned about its normal, then tilted about an in-plane axis at `direction_deg`.
Matrix3d boardRotation(double tilt_deg, double direction_deg, double turn_deg) {
  const double d = degToRad(direction_deg);
  const Eigen::AngleAxisd tilt(degToRad(tilt_deg), Vector3d(std::cos(d), std::sin(d), 0));
  return tilt.toRotationMatrix() * geometry::rotZ(degToRad(turn_deg));
}

using Polygon = std::vector<Vector2d>;

// The part of a convex polygon where n . p <= d (Sutherland-Hodgman, one edge).
Polygon clip(const Polygon& polygon, const Vector2d& n, double d) {
  Polygon out;
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const Vector2d& p = polygon[i];
    const Vector2d& q = polygon[(i + 1) % polygon.size()];
    const double fp = n.dot(p) - d;
    const double fq = n.dot(q) - d;
    if (fp <= 0) out.push_back(p);
    if ((fp < 0 && fq > 0) || (fp > 0 && fq < 0)) out.push_back(p + (q - p) * (fp / (fp - fq)));
  }
  return out;
}

// How far inside the view rectangle the board's centre must stay (normalised, at depth z): the
// rotated board's half size seen at its nearest corner's depth, plus the margin.
Vector2d halfSize(const Cell& cell, const Matrix3d& camera_R_target, double z) {
  Vector2d half = Vector2d::Zero();
  double nearest = z;
  for (const double sx : {-0.5, 0.5}) {
    for (const double sy : {-0.5, 0.5}) {
      const Vector3d d =
          camera_R_target * Vector3d(sx * cell.board_size.x(), sy * cell.board_size.y(), 0);
      half = half.cwiseMax(d.head<2>().cwiseAbs());
      nearest = std::min(nearest, z + d.z());
    }
  }
  if (nearest < 1.0) return Vector2d::Constant(std::numeric_limits<double>::infinity());
  return half / nearest +
         Vector2d(cell.margin_px / cell.camera.fx, cell.margin_px / cell.camera.fy);
}

// Board centres (normalised x/z, y/z at depth z) in [lo, hi] that keep the flange origin in the
// reach box. The flange origin is affine in the centre's position, so the box cuts the rectangle
// by six half-planes.
Polygon reachableCentres(const Cell& cell, const Matrix3d& camera_R_target, double z,
                         const Vector2d& lo, const Vector2d& hi) {
  Polygon region = {lo, Vector2d(hi.x(), lo.y()), hi, Vector2d(lo.x(), hi.y())};
  const Matrix3d& base_R_camera = cell.base_T_camera.linear();
  const Vector3d offset = camera_R_target * (cell.target_T_flange.translation() - cell.centre);
  const Vector3d f0 = cell.base_T_camera * (Vector3d(0, 0, z) + offset);
  constexpr double kInside = 1e-6;  // mm, so that rounding keeps the result inside the box
  for (int k = 0; k < 3 && !region.empty(); ++k) {
    const Vector2d n = z * Vector2d(base_R_camera(k, 0), base_R_camera(k, 1));
    region = clip(region, n, cell.box_max[k] - kInside - f0[k]);
    region = clip(region, -n, f0[k] - cell.box_min[k] - kInside);
  }
  return region;
}

double triangleArea(const Vector2d& a, const Vector2d& b, const Vector2d& c) {
  return 0.5 * std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
}

// A uniform point of a convex polygon (fan triangles by area), or its centroid; none for a
// polygon without area.
std::optional<Vector2d> pointIn(const Polygon& polygon, Random* random) {
  std::vector<double> area(polygon.size(), 0.0);
  double total = 0;
  Vector2d centroid = Vector2d::Zero();
  for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
    area[i] = triangleArea(polygon[0], polygon[i], polygon[i + 1]);
    total += area[i];
    centroid += area[i] * (polygon[0] + polygon[i] + polygon[i + 1]) / 3.0;
  }
  if (!(total > 1e-12)) return std::nullopt;
  if (!random) return centroid / total;
  double pick = random->unit() * total;
  std::size_t i = 1;
  while (i + 2 < polygon.size() && pick > area[i]) pick -= area[i++];
  double s = random->unit();
  double t = random->unit();
  if (s + t > 1) {
    s = 1 - s;
    t = 1 - t;
  }
  return polygon[0] + s * (polygon[i] - polygon[0]) + t * (polygon[i + 1] - polygon[0]);
}

}  // namespace

Reject tryPose(const Cell& cell, const Attempt& a, Random* random, PlannedPose* out) {
  const Matrix3d camera_R_target = boardRotation(a.tilt_deg, a.direction_deg, a.turn_deg);
  const Vector2d half = halfSize(cell, camera_R_target, a.depth_mm);
  const Vector2d lo = cell.view_min + half;
  const Vector2d hi = cell.view_max - half;
  if (!(lo.x() < hi.x() && lo.y() < hi.y())) return kNoRoom;
  const Polygon region = reachableCentres(cell, camera_R_target, a.depth_mm, lo, hi);
  const std::optional<Vector2d> xy = pointIn(region, random);
  if (!xy) return kReach;
  const Vector3d centre_camera = a.depth_mm * Vector3d(xy->x(), xy->y(), 1.0);
  const Transform camera_T_target =
      geometry::makeTransform(camera_R_target, centre_camera - camera_R_target * cell.centre);
  const Reject reject = checkView(cell, camera_T_target);
  if (reject != kNone) return reject;
  out->camera_T_target = camera_T_target;
  out->base_T_flange = cell.base_T_camera * camera_T_target * cell.target_T_flange;
  out->depth_mm = a.depth_mm;
  out->tilt_deg = std::abs(a.tilt_deg);
  out->turn_deg = a.turn_deg;
  return kNone;
}

// The depths the analytic bounds allow for any pose: nearest where the board could fit (its
// smaller side, fully tilted, across the larger image side), farthest where its diagonal could
// still span the minimum extent. Generous on purpose; the scan finds the real limits.
std::pair<double, double> depthBounds(const Cell& cell) {
  const auto& c = cell.camera;
  const double f_min = std::min(c.fx, c.fy);
  const double f_max = std::max(c.fx, c.fy);
  const double small_side = std::max(cell.board_size.minCoeff(), 1.0);
  const double near = 0.5 * f_min * small_side * std::cos(degToRad(cell.max_tilt_deg)) /
                      std::max(c.width, c.height);
  const double far = 1.3 * f_max * cell.board_size.norm() / cell.min_extent_px;
  return {std::max(near, 1.0), std::max(far, near + 1.0)};
}

// Depths along the optical axis of the reach box's corners (flange origin).
std::pair<double, double> boxDepths(const Cell& cell) {
  const Transform camera_T_base = cell.base_T_camera.inverse();
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (int corner = 0; corner < 8; ++corner) {
    const Vector3d p((corner & 1) ? cell.box_max.x() : cell.box_min.x(),
                     (corner & 2) ? cell.box_max.y() : cell.box_min.y(),
                     (corner & 4) ? cell.box_max.z() : cell.box_min.z());
    const double z = (camera_T_base * p).z();
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  return {lo, hi};
}

// How far the board's centre can be from the flange origin.
double leverMm(const Cell& cell) {
  return (cell.target_T_flange.translation() - cell.centre).norm();
}

namespace {

// Whether any pose at this depth is usable: the facing, centred one, then random ones.
bool feasibleAt(const Cell& cell, double depth_mm, Random& random, Counts& counts) {
  PlannedPose pose;
  Reject r = tryPose(cell, {depth_mm, 0, 0, 0}, nullptr, &pose);
  for (int k = 0; r != kNone && k < kScanAttempts; ++k) {
    ++counts[r];
    const Attempt a{depth_mm, random.range(0, cell.max_tilt_deg), random.range(0, 360),
                    random.range(-cell.max_turn_deg, cell.max_turn_deg)};
    r = tryPose(cell, a, &random, &pose);
  }
  return r == kNone;
}

// Narrows the step [outside, inside] to the feasibility edge.
double bisectEdge(const Cell& cell, double outside, double inside, Random& random, Counts& counts) {
  for (int k = 0; k < kBisections; ++k) {
    const double mid = 0.5 * (outside + inside);
    (feasibleAt(cell, mid, random, counts) ? inside : outside) = mid;
  }
  return inside;
}

}  // namespace

DepthRange scanDepths(const Cell& cell, Random& random, Counts& counts) {
  const auto [board_near, board_far] = depthBounds(cell);
  const auto [box_near, box_far] = boxDepths(cell);
  const double near = std::max(board_near, box_near - leverMm(cell));
  const double far = std::min(board_far, box_far + leverMm(cell));
  if (far < near) return {};
  std::vector<double> z(kScanSteps);
  std::vector<bool> ok(kScanSteps);
  for (int k = 0; k < kScanSteps; ++k) {
    z[k] = near + (far - near) * k / (kScanSteps - 1);
    ok[k] = feasibleAt(cell, z[k], random, counts);
  }
  const auto first = std::find(ok.begin(), ok.end(), true);
  if (first == ok.end()) return {};
  const auto last = std::find(ok.rbegin(), ok.rend(), true);
  const auto i = static_cast<std::size_t>(first - ok.begin());
  const auto j = static_cast<std::size_t>(ok.rend() - last - 1);
  DepthRange range{true, z[i], z[j]};
  if (i > 0) range.lo = bisectEdge(cell, z[i - 1], z[i], random, counts);
  if (j + 1 < z.size()) range.hi = bisectEdge(cell, z[j + 1], z[j], random, counts);
  return range;
}

namespace {

// What each slot aims at: depths stratified over the range; tilt directions on the golden-angle
// sequence (any run of them covers the circle); tilt sizes area-uniform over the tilt disc and
// turns uniform, each stratified and shuffled so that none follows the depth.
std::vector<Attempt> slotTargets(const Cell& cell, int n, const DepthRange& range, Random& random) {
  std::vector<int> tilt_rank(static_cast<std::size_t>(n));
  std::iota(tilt_rank.begin(), tilt_rank.end(), 0);
  std::vector<int> turn_rank = tilt_rank;
  random.shuffle(tilt_rank);
  random.shuffle(turn_rank);
  const double phase = random.range(0, 360);
  std::vector<Attempt> slots;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    Attempt a;
    a.depth_mm = range.lo + (range.hi - range.lo) * (i + random.range(0.15, 0.85)) / n;
    a.tilt_deg = cell.max_tilt_deg * std::sqrt((tilt_rank[k] + random.unit()) / n);
    a.direction_deg = std::fmod(phase + i * kGoldenAngleDeg, 360.0);
    a.turn_deg = cell.max_turn_deg * (2.0 * (turn_rank[k] + random.unit()) / n - 1.0);
    slots.push_back(a);
  }
  return slots;
}

bool repeats(const PlannedPose& pose, const std::vector<PlannedPose>& accepted) {
  return std::any_of(accepted.begin(), accepted.end(), [&](const PlannedPose& other) {
    return geometry::translationDistance(pose.base_T_flange, other.base_T_flange) <
               kMinSeparationMm &&
           geometry::rotationAngleDeg(pose.base_T_flange, other.base_T_flange) < kMinSeparationDeg;
  });
}

// Finds a pose for a slot: its own angles first, then (level by level) another tilt direction,
// a smaller turn (an elongated board fits better straight) and then a smaller tilt; the depth
// stays, it is what the plan is for.
bool fillSlot(const Cell& cell, const Attempt& target, const std::vector<PlannedPose>& accepted,
              Random& random, Counts& counts, PlannedPose* out) {
  for (int k = 0; k < kSlotAttempts; ++k) {
    const int level = k / kAttemptsPerLevel;
    Attempt a = target;
    a.turn_deg *= std::max(0.0, 1.0 - 0.25 * level);
    a.tilt_deg *= std::clamp(1.0 - 0.15 * (level - 2), 0.0, 1.0);
    if (level > 0) a.direction_deg += random.range(-30, 30);
    const bool centred = level >= 3 && k % kAttemptsPerLevel == 0;
    Reject r = tryPose(cell, a, centred ? nullptr : &random, out);
    if (r == kNone && repeats(*out, accepted)) r = kRepeat;
    if (r == kNone) return true;
    ++counts[r];
    // No lateral position helps: on to the next level.
    if (r == kNoRoom) k = (level + 1) * kAttemptsPerLevel - 1;
  }
  return false;
}

std::vector<PlannedPose> fillSlots(const Cell& cell, int count, const DepthRange& range,
                                   Random& random, Counts& counts) {
  std::vector<PlannedPose> poses;
  std::vector<Attempt> retry;
  for (const Attempt& slot : slotTargets(cell, count, range, random)) {
    PlannedPose pose;
    if (fillSlot(cell, slot, poses, random, counts, &pose)) {
      poses.push_back(pose);
    } else {
      retry.push_back(slot);
    }
  }
  // A slot whose depth admits nothing new (a gap in the range) gets other depths.
  for (std::size_t k = 0; k < 3 * retry.size() && poses.size() < std::size_t(count); ++k) {
    Attempt a = retry[k % retry.size()];
    a.depth_mm = random.range(range.lo, range.hi);
    PlannedPose pose;
    if (fillSlot(cell, a, poses, random, counts, &pose)) poses.push_back(pose);
  }
  return poses;
}

}  // namespace
}  // namespace plan_internal

Plan planPoses(const PlanRequest& request) {
  using namespace plan_internal;
  Plan plan;
  if (const auto invalid = invalidRequest(request)) {
    plan.message = *invalid;
    return plan;
  }
  const Cell cell = makeCell(request);
  Random random(request.seed);
  Counts counts{};
  const DepthRange range = scanDepths(cell, random, counts);
  if (!range.found) {
    plan.message = noPoseMessage(cell);
    return plan;
  }
  plan.depth_min_mm = range.lo;
  plan.depth_max_mm = range.hi;
  if (range.hi - range.lo < kMinDepthSpread * 0.5 * (range.lo + range.hi)) {
    plan.message = narrowMessage(cell, range);
    return plan;
  }
  counts = Counts{};
  std::vector<PlannedPose> poses = fillSlots(cell, request.count, range, random, counts);
  const Vector3d box_centre = 0.5 * (request.reach_min + request.reach_max);
  for (std::size_t i : walkingOrder(poses, box_centre)) plan.poses.push_back(poses[i]);
  if (plan.poses.size() < static_cast<std::size_t>(request.count)) {
    plan.message = shortMessage(cell, request, plan.poses.size(), counts);
    return plan;
  }
  plan.ok = true;
  plan.message = planSummary(plan.poses);
  return plan;
}

}  // namespace pickcell::calibration
