#include "opencv_handeye.hpp"

#include <Eigen/Core>  // before OpenCV's Eigen bridge, which needs it
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace pickcell::bench {
namespace {

cv::Mat rotationOf(const geometry::Transform& t) {
  cv::Mat r;
  const Eigen::Matrix3d m = t.linear();
  cv::eigen2cv(m, r);
  return r;
}

cv::Mat translationOf(const geometry::Transform& t) {
  cv::Mat v;
  const Eigen::Vector3d tr = t.translation();
  cv::eigen2cv(tr, v);
  return v;
}

geometry::Transform fromCv(const cv::Mat& r, const cv::Mat& t) {
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  cv::cv2eigen(r, rotation);
  cv::cv2eigen(t, translation);
  return geometry::orthonormalised(geometry::makeTransform(rotation, translation).matrix());
}

void split(const std::vector<geometry::Transform>& transforms, std::vector<cv::Mat>& rotations,
           std::vector<cv::Mat>& translations) {
  for (const auto& t : transforms) {
    rotations.push_back(rotationOf(t));
    translations.push_back(translationOf(t));
  }
}

}  // namespace

std::vector<OpenCvMethod> allOpenCvMethods() {
  return {OpenCvMethod::kTsai,    OpenCvMethod::kPark,       OpenCvMethod::kHoraud,
          OpenCvMethod::kAndreff, OpenCvMethod::kDaniilidis, OpenCvMethod::kShah,
          OpenCvMethod::kLi};
}

std::string openCvMethodName(OpenCvMethod method) {
  switch (method) {
    case OpenCvMethod::kTsai:
      return "OpenCV Tsai";
    case OpenCvMethod::kPark:
      return "OpenCV Park";
    case OpenCvMethod::kHoraud:
      return "OpenCV Horaud";
    case OpenCvMethod::kAndreff:
      return "OpenCV Andreff";
    case OpenCvMethod::kDaniilidis:
      return "OpenCV Daniilidis";
    case OpenCvMethod::kShah:
      return "OpenCV Shah";
    case OpenCvMethod::kLi:
      return "OpenCV Li";
  }
  return "?";
}

geometry::Transform averageTransforms(const std::vector<geometry::Transform>& transforms) {
  Eigen::Matrix3d rotation_sum = Eigen::Matrix3d::Zero();
  Eigen::Vector3d translation_sum = Eigen::Vector3d::Zero();
  for (const auto& t : transforms) {
    rotation_sum += t.linear();
    translation_sum += t.translation();
  }
  const double n = static_cast<double>(transforms.size());
  return geometry::orthonormalised(
      geometry::makeTransform(rotation_sum / n, translation_sum / n).matrix());
}

OpenCvHandEye calibrateWithOpenCv(OpenCvMethod method,
                                  const std::vector<geometry::Transform>& base_T_flange,
                                  const std::vector<geometry::Transform>& camera_T_target) {
  OpenCvHandEye out;
  std::vector<cv::Mat> r_target, t_target;
  split(camera_T_target, r_target, t_target);
  cv::Mat r_out, t_out;
  if (method == OpenCvMethod::kShah || method == OpenCvMethod::kLi) {
    // cTw = cTg gTb bTw with OpenCV's names; here "gripper" is our base (rigid to the camera),
    // "base" our flange and "world" our target.
    std::vector<cv::Mat> r_robot, t_robot;
    split(base_T_flange, r_robot, t_robot);
    cv::Mat r_world, t_world;
    cv::calibrateRobotWorldHandEye(
        r_target, t_target, r_robot, t_robot, r_world, t_world, r_out, t_out,
        method == OpenCvMethod::kShah ? cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH
                                      : cv::CALIB_ROBOT_WORLD_HAND_EYE_LI);
    out.base_T_camera = fromCv(r_out, t_out).inverse();
    out.flange_T_target = fromCv(r_world, t_world).inverse();
    return out;
  }
  std::vector<geometry::Transform> flange_T_base;
  for (const auto& t : base_T_flange) flange_T_base.push_back(t.inverse());
  std::vector<cv::Mat> r_robot, t_robot;
  split(flange_T_base, r_robot, t_robot);
  cv::HandEyeCalibrationMethod cv_method = cv::CALIB_HAND_EYE_TSAI;
  switch (method) {
    case OpenCvMethod::kPark:
      cv_method = cv::CALIB_HAND_EYE_PARK;
      break;
    case OpenCvMethod::kHoraud:
      cv_method = cv::CALIB_HAND_EYE_HORAUD;
      break;
    case OpenCvMethod::kAndreff:
      cv_method = cv::CALIB_HAND_EYE_ANDREFF;
      break;
    case OpenCvMethod::kDaniilidis:
      cv_method = cv::CALIB_HAND_EYE_DANIILIDIS;
      break;
    default:
      break;
  }
  cv::calibrateHandEye(r_robot, t_robot, r_target, t_target, r_out, t_out, cv_method);
  out.base_T_camera = fromCv(r_out, t_out);
  std::vector<geometry::Transform> flange_T_target;
  for (std::size_t i = 0; i < base_T_flange.size(); ++i) {
    flange_T_target.push_back(base_T_flange[i].inverse() * out.base_T_camera * camera_T_target[i]);
  }
  out.flange_T_target = averageTransforms(flange_T_target);
  return out;
}

}  // namespace pickcell::bench
