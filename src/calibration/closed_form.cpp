#include "calibration/closed_form.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace pickcell::calibration {
namespace {

using geometry::Transform;

cv::Mat rotationMat(const Transform& t) {
  cv::Mat r(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r.at<double>(i, j) = t.linear()(i, j);
  }
  return r;
}

cv::Mat translationMat(const Transform& t) {
  cv::Mat v(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) v.at<double>(i, 0) = t.translation()(i);
  return v;
}

Transform fromMats(const cv::Mat& r, const cv::Mat& t) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = r.at<double>(i, j);
    m(i, 3) = t.at<double>(i, 0);
  }
  return geometry::orthonormalised(m);
}

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

}  // namespace

MotionCheck checkMotion(const std::vector<Transform>& base_T_flange, double min_rotation_deg,
                        double min_axis_angle_deg) {
  MotionCheck check;
  std::vector<Eigen::Vector3d> axes;
  double largest = 0;
  std::size_t reference = 0;
  for (std::size_t i = 0; i < base_T_flange.size(); ++i) {
    for (std::size_t j = i + 1; j < base_T_flange.size(); ++j) {
      // Relative rotation in the flange frame: the B of AX = XB.
      const Eigen::AngleAxisd relative(base_T_flange[i].linear().transpose() *
                                       base_T_flange[j].linear());
      const double angle = geometry::radToDeg(std::abs(relative.angle()));
      if (angle <= min_rotation_deg) continue;
      if (angle > largest) {
        largest = angle;
        reference = axes.size();
      }
      axes.push_back(relative.axis());
    }
  }
  check.significant_pairs = static_cast<int>(axes.size());
  for (const auto& axis : axes) {
    const double cosine = std::min(1.0, std::abs(axis.dot(axes[reference])));
    check.axis_spread_deg = std::max(check.axis_spread_deg, geometry::radToDeg(std::acos(cosine)));
  }
  std::ostringstream msg;
  if (axes.empty()) {
    msg << "no two flange poses differ in rotation by more than " << min_rotation_deg
        << " deg; tilt the target about two different axes between samples";
  } else if (check.axis_spread_deg < min_axis_angle_deg) {
    msg << "all " << axes.size() << " relative rotations larger than " << min_rotation_deg
        << " deg turn about nearly the same axis (largest spread " << check.axis_spread_deg
        << " deg, need " << min_axis_angle_deg
        << "); the translation along that axis cannot be observed; add poses tilted about a "
           "second, non-parallel axis";
  } else {
    check.ok = true;
    msg << axes.size() << " significant relative rotations, axis spread " << check.axis_spread_deg
        << " deg";
  }
  check.message = msg.str();
  return check;
}

Transform chainCameraTTarget(Mount mount, const Transform& base_T_flange,
                             const Transform& robot_T_camera, const Transform& robot_T_target) {
  if (mount == Mount::kEyeToHand) return robot_T_camera.inverse() * base_T_flange * robot_T_target;
  return robot_T_camera.inverse() * base_T_flange.inverse() * robot_T_target;
}

Transform impliedCorrection(Mount mount, const Transform& base_T_flange,
                            const Transform& robot_T_camera, const Transform& robot_T_target,
                            const Transform& camera_T_target) {
  Transform true_base_T_flange;
  if (mount == Mount::kEyeToHand) {
    true_base_T_flange = robot_T_camera * camera_T_target * robot_T_target.inverse();
  } else {
    true_base_T_flange = robot_T_target * camera_T_target.inverse() * robot_T_camera.inverse();
  }
  return base_T_flange.inverse() * true_base_T_flange;
}

ClosedForm closedFormHandEye(Mount mount, const std::vector<Transform>& base_T_flange,
                             const std::vector<Transform>& camera_T_target) {
  ClosedForm result;
  if (base_T_flange.size() < 3 || base_T_flange.size() != camera_T_target.size()) {
    result.failure = "the closed-form start needs at least 3 views";
    return result;
  }
  // cv::calibrateRobotWorldHandEye solves A_i X = Z B_i with A_i = camera_T_world and
  // B_i = gripper_T_base. Eye-to-hand: the world is the target and the "gripper" is our base,
  // the "base" our flange, so A_i = camera_T_target, B_i = base_T_flange, X = target_T_flange,
  // Z = camera_T_base. Eye-in-hand: A_i = camera_T_target, B_i = flange_T_base,
  // X = target_T_base, Z = camera_T_flange.
  std::vector<cv::Mat> r_a, t_a, r_b, t_b;
  for (std::size_t i = 0; i < base_T_flange.size(); ++i) {
    r_a.push_back(rotationMat(camera_T_target[i]));
    t_a.push_back(translationMat(camera_T_target[i]));
    const Transform b = mount == Mount::kEyeToHand ? base_T_flange[i] : base_T_flange[i].inverse();
    r_b.push_back(rotationMat(b));
    t_b.push_back(translationMat(b));
  }
  cv::Mat r_x, t_x, r_z, t_z;
  try {
    cv::calibrateRobotWorldHandEye(r_a, t_a, r_b, t_b, r_x, t_x, r_z, t_z,
                                   cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH);
  } catch (const std::exception& e) {
    result.failure = std::string("cv::calibrateRobotWorldHandEye failed: ") + e.what();
    return result;
  }
  if (r_x.empty() || r_z.empty() || !cv::checkRange(r_x) || !cv::checkRange(t_x) ||
      !cv::checkRange(r_z) || !cv::checkRange(t_z)) {
    result.failure = "cv::calibrateRobotWorldHandEye returned no finite solution";
    return result;
  }
  result.robot_T_target = fromMats(r_x, t_x).inverse();
  result.robot_T_camera = fromMats(r_z, t_z).inverse();
  result.ok = true;
  return result;
}

ClosedForm robustClosedFormHandEye(Mount mount, const std::vector<Transform>& base_T_flange,
                                   const std::vector<Transform>& camera_T_target) {
  const std::size_t n = base_T_flange.size();
  std::vector<int> kept(n);
  for (std::size_t i = 0; i < n; ++i) kept[i] = static_cast<int>(i);
  ClosedForm best;
  for (int round = 0; round < 3; ++round) {
    std::vector<Transform> flange, camera;
    for (int i : kept) {
      flange.push_back(base_T_flange[static_cast<std::size_t>(i)]);
      camera.push_back(camera_T_target[static_cast<std::size_t>(i)]);
    }
    ClosedForm current = closedFormHandEye(mount, flange, camera);
    if (!current.ok) return round == 0 ? current : best;
    best = current;
    // Consistency of every sample with this solution; a gross error in one recorded pose shows
    // as an implied correction far above the typical one.
    std::vector<double> mm(n), deg(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Transform d = impliedCorrection(mount, base_T_flange[i], current.robot_T_camera,
                                            current.robot_T_target, camera_T_target[i]);
      mm[i] = d.translation().norm();
      deg[i] = geometry::radToDeg(Eigen::AngleAxisd(d.linear()).angle());
    }
    const double limit_mm = 4.0 * std::max(median(mm), 0.05);
    const double limit_deg = 4.0 * std::max(median(deg), 0.005);
    std::vector<int> next;
    std::vector<int> dropped;
    for (std::size_t i = 0; i < n; ++i) {
      if (mm[i] <= limit_mm && deg[i] <= limit_deg) {
        next.push_back(static_cast<int>(i));
      } else {
        dropped.push_back(static_cast<int>(i));
      }
    }
    best.inconsistent = dropped;
    // Never let the check eat the data: keep the previous set if too much would go.
    if (next.size() < std::max<std::size_t>(3, (n + 1) / 2) || next == kept) break;
    kept = next;
  }
  return best;
}

}  // namespace pickcell::calibration
