// Start values from the views alone: PnP per view, and Zhang's calibration for kEstimate.
#include <algorithm>
#include <exception>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "calibration/cost_functions.hpp"
#include "calibration/solver_internal.hpp"

namespace pickcell::calibration::internal {
namespace {

geometry::Transform fromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = r.at<double>(i, j);
    m(i, 3) = tvec.at<double>(i, 0);
  }
  return geometry::orthonormalised(m);
}

bool isPlanar(const std::vector<Eigen::Vector3d>& points) {
  for (const auto& p : points) {
    if (std::abs(p.z()) > 1e-9) return false;
  }
  return true;
}

}  // namespace

bool estimateViewPoses(const vision::CameraIntrinsics& camera, std::vector<View>* views,
                       std::string* failure) {
  const cv::Mat k = camera.cameraMatrix();
  const cv::Mat dist = camera.distCoeffs();
  for (auto& view : *views) {
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (const auto& p : view.object_points) object.emplace_back(p.x(), p.y(), p.z());
    for (const auto& p : view.image_points) image.emplace_back(p.x(), p.y());
    cv::Mat rvec, tvec;
    bool ok = false;
    try {
      // IPPE's planar solution is close enough to start the bundle, which refines every pose;
      // an LM refinement here would cost more than all the other start values together.
      const bool planar = isPlanar(view.object_points);
      ok = cv::solvePnP(object, image, k, dist, rvec, tvec, false,
                        planar ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_SQPNP);
      if (ok && !planar) cv::solvePnPRefineLM(object, image, k, dist, rvec, tvec);
    } catch (const std::exception& e) {
      *failure = "PnP failed for sample '" + view.name + "': " + e.what();
      return false;
    }
    if (!ok || !cv::checkRange(rvec) || !cv::checkRange(tvec)) {
      *failure = "PnP found no pose for sample '" + view.name + "'";
      return false;
    }
    view.camera_T_target = fromRvecTvec(rvec, tvec);
  }
  return true;
}

bool estimateIntrinsics(const vision::CameraIntrinsics& nominal, bool refine_k3,
                        std::vector<View>* views, vision::CameraIntrinsics* camera,
                        std::string* failure) {
  if (nominal.width <= 0 || nominal.height <= 0) {
    *failure = "estimating intrinsics needs the image size (initial_intrinsics.width/height)";
    return false;
  }
  // Zhang's method on a spread subset: the bundle refines everything afterwards, and
  // cv::calibrateCamera's dense solver grows quickly with the number of views.
  constexpr std::size_t kMaxViews = 12;
  std::vector<std::size_t> subset;
  const std::size_t n = views->size();
  for (std::size_t k = 0; k < std::min(n, kMaxViews); ++k) {
    subset.push_back(n <= kMaxViews ? k : (k * (n - 1)) / (kMaxViews - 1));
  }
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  for (std::size_t index : subset) {
    const View& view = (*views)[index];
    if (!isPlanar(view.object_points)) {
      *failure = "estimating intrinsics needs a planar target (all object points at z = 0)";
      return false;
    }
    auto& o = object.emplace_back();
    auto& i = image.emplace_back();
    for (const auto& p : view.object_points) {
      o.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.0f);
    }
    for (const auto& p : view.image_points) {
      i.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    }
  }
  cv::Mat k, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    const int flags = refine_k3 ? 0 : cv::CALIB_FIX_K3;
    cv::calibrateCamera(object, image, cv::Size(nominal.width, nominal.height), k, dist, rvecs,
                        tvecs, flags);
  } catch (const std::exception& e) {
    *failure = std::string("cv::calibrateCamera failed: ") + e.what();
    return false;
  }
  if (!cv::checkRange(k) || !cv::checkRange(dist)) {
    *failure = "cv::calibrateCamera returned no finite intrinsics";
    return false;
  }
  std::array<double, kIntrinsicsSize> p{};
  p[kFx] = k.at<double>(0, 0);
  p[kFy] = k.at<double>(1, 1);
  p[kCx] = k.at<double>(0, 2);
  p[kCy] = k.at<double>(1, 2);
  // OpenCV's distortion vector is k1 k2 p1 p2 k3, as the block from kK1 on.
  for (int i = 0; kK1 + i < kIntrinsicsSize && i < static_cast<int>(dist.total()); ++i) {
    p[static_cast<std::size_t>(kK1 + i)] = dist.at<double>(i);
  }
  *camera = vision::CameraIntrinsics::fromParameters(p, nominal.width, nominal.height, true);
  return estimateViewPoses(*camera, views, failure);
}

}  // namespace pickcell::calibration::internal
