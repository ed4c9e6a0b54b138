// Residuals of the hand-eye bundle adjustment: templated functors, each with a Create() that
// wraps it in a ceres::AutoDiffCostFunction of the block sizes below, and the pose prior.
//
// Unknowns and their storage (all lengths mm, angles rad):
//   robot_T_camera  : unit quaternion (w, x, y, z) + translation (3)   [ceres::QuaternionManifold]
//   robot_T_target  : unit quaternion (w, x, y, z) + translation (3)
//   correction_i    : 6 numbers per sample, rotation vector w (rad) then translation t (mm); the
//                     rigid transform D_i = [R(w) | t] with
//                       base_T_flange_true_i = base_T_flange_recorded_i * D_i
//                     i.e. the correction acts in the recorded flange frame: t is the flange
//                     origin's displacement (|t| in any frame) and w its rotation about itself.
//   intrinsics      : fx fy cx cy k1 k2 p1 p2 k3 (vision::projectPoint's order; kFx ... kK3)
//
// Eye-to-hand (robot_T_camera = base_T_camera, robot_T_target = flange_T_target):
//   p_cam = inverse(base_T_camera) * base_T_flange_rec * D * flange_T_target * p_target
// Eye-in-hand (robot_T_camera = flange_T_camera, robot_T_target = base_T_target):
//   p_cam = inverse(flange_T_camera) * inverse(D) * flange_T_base_rec * base_T_target * p_target
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/normal_prior.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration {

/// Parameter block sizes (see the file comment).
constexpr int kQuaternionSize = 4;
constexpr int kTranslationSize = 3;
constexpr int kCorrectionSize = 6;
constexpr int kIntrinsicsSize = vision::kIntrinsicParameterCount;

/// Indices into the intrinsics block.
constexpr int kFx = 0;
constexpr int kFy = 1;
constexpr int kCx = 2;
constexpr int kCy = 3;
constexpr int kK1 = 4;
constexpr int kK2 = 5;
constexpr int kP1 = 6;
constexpr int kP2 = 7;
constexpr int kK3 = 8;
static_assert(kK3 + 1 == kIntrinsicsSize);

/// Pixel residuals of all detected points of one view: (projected - observed) / pixel_sigma,
/// x then y per point. One block per view (rather than per point) lets the chain be composed
/// once per evaluation and gives the Schur eliminator dense per-view blocks.
class ViewReprojectionResidual {
 public:
  /// Blocks: camera q, t; target q, t; correction; intrinsics. 2 residuals per point.
  using Cost = ceres::AutoDiffCostFunction<ViewReprojectionResidual, ceres::DYNAMIC,
                                           kQuaternionSize, kTranslationSize, kQuaternionSize,
                                           kTranslationSize, kCorrectionSize, kIntrinsicsSize>;

  /// `recorded_robot` is base_T_flange as recorded (eye-to-hand) or its inverse flange_T_base
  /// (eye-in-hand): the transform between the two unknowns in the chain.
  ViewReprojectionResidual(bool eye_in_hand, const geometry::Transform& recorded_robot,
                           std::vector<Eigen::Vector3d> object_points,
                           std::vector<Eigen::Vector2d> observed, double pixel_sigma,
                           double circle_radius_mm = 0)
      : eye_in_hand_(eye_in_hand),
        recorded_rotation_(recorded_robot.linear()),
        recorded_translation_(recorded_robot.translation()),
        object_points_(std::move(object_points)),
        observed_(std::move(observed)),
        inverse_sigma_(1.0 / pixel_sigma),
        circle_radius_sq_(circle_radius_mm * circle_radius_mm) {}

  /// The cost function (caller owns it; a ceres::Problem takes ownership).
  static Cost* Create(bool eye_in_hand, const geometry::Transform& recorded_robot,
                      std::vector<Eigen::Vector3d> object_points,
                      std::vector<Eigen::Vector2d> observed, double pixel_sigma,
                      double circle_radius_mm = 0) {
    auto* functor =
        new ViewReprojectionResidual(eye_in_hand, recorded_robot, std::move(object_points),
                                     std::move(observed), pixel_sigma, circle_radius_mm);
    return new Cost(functor, functor->residualCount());
  }

  int residualCount() const { return 2 * static_cast<int>(observed_.size()); }

  template <typename T>
  bool operator()(const T* camera_q, const T* camera_t, const T* target_q, const T* target_t,
                  const T* correction, const T* intrinsics, T* residual) const {
    using Matrix3 = Eigen::Matrix<T, 3, 3>;
    using Vector3 = Eigen::Matrix<T, 3, 1>;
    const Matrix3 r_x = rotation(camera_q);
    const Matrix3 r_y = rotation(target_q);
    Eigen::Matrix<T, 3, 3, Eigen::RowMajor> r_d;
    ceres::AngleAxisToRotationMatrix(correction, ceres::RowMajorAdapter3x3(r_d.data()));
    const Matrix3 r_m = recorded_rotation_.cast<T>();
    const Vector3 t_m = recorded_translation_.cast<T>();
    const Vector3 t_x(camera_t[0], camera_t[1], camera_t[2]);
    const Vector3 t_y(target_t[0], target_t[1], target_t[2]);
    const Vector3 t_d(correction[3], correction[4], correction[5]);
    // camera_T_target as one rotation and translation.
    Matrix3 r;
    Vector3 t;
    if (!eye_in_hand_) {
      // inverse(base_T_camera) * base_T_flange_rec * D * flange_T_target
      r = r_x.transpose() * (r_m * (r_d * r_y));
      t = r_x.transpose() * (r_m * (r_d * t_y + t_d) + t_m - t_x);
    } else {
      // inverse(flange_T_camera) * inverse(D) * flange_T_base_rec * base_T_target
      r = r_x.transpose() * (r_d.transpose() * (r_m * r_y));
      t = r_x.transpose() * (r_d.transpose() * (r_m * t_y + t_m - t_d) - t_x);
    }
    // Per point, the constants stay doubles: with Jets, a Jet-by-double product costs a third
    // of a Jet-by-Jet one, and these loops are most of the solver's time.
    for (std::size_t k = 0; k < object_points_.size(); ++k) {
      const Eigen::Vector3d& q = object_points_[k];
      T p[3];
      for (int row = 0; row < 3; ++row) {
        p[row] = r(row, 0) * q.x() + r(row, 1) * q.y() + r(row, 2) * q.z() + t(row);
      }
      if (circle_radius_sq_ > 0) {
        T dx, dy;
        vision::circleImageCentreShift(r(2, 0), r(2, 1), p[2], circle_radius_sq_, &dx, &dy);
        for (int row = 0; row < 3; ++row) p[row] += r(row, 0) * dx + r(row, 1) * dy;
      }
      T pixel[2];
      vision::projectPoint(intrinsics, p, pixel);
      residual[2 * k] = (pixel[0] - observed_[k].x()) * inverse_sigma_;
      residual[2 * k + 1] = (pixel[1] - observed_[k].y()) * inverse_sigma_;
    }
    return true;
  }

 private:
  template <typename T>
  static Eigen::Matrix<T, 3, 3> rotation(const T* q) {
    Eigen::Matrix<T, 3, 3, Eigen::RowMajor> m;
    ceres::QuaternionToRotation(q, ceres::RowMajorAdapter3x3(m.data()));
    return m;
  }

  bool eye_in_hand_;
  Eigen::Matrix3d recorded_rotation_;
  Eigen::Vector3d recorded_translation_;
  std::vector<Eigen::Vector3d> object_points_;
  std::vector<Eigen::Vector2d> observed_;
  double inverse_sigma_;
  double circle_radius_sq_;  ///< mm^2; 0: point features (see vision::circleImageCentreShift)
};

/// A view's pixel residuals as a function of its pose correction alone, every other block held
/// at the given values: for the 6-column Jacobian (the information about the correction), at a
/// fraction of the cost of differentiating all of ViewReprojectionResidual's 29 parameters.
class ViewResidualOfCorrection {
 public:
  using Cost =
      ceres::AutoDiffCostFunction<ViewResidualOfCorrection, ceres::DYNAMIC, kCorrectionSize>;

  /// `view` must outlive this functor; the held values are copied.
  ViewResidualOfCorrection(const ViewReprojectionResidual& view, const double* camera_q,
                           const double* camera_t, const double* target_q, const double* target_t,
                           const double* intrinsics)
      : view_(view) {
    std::copy(camera_q, camera_q + kQuaternionSize, camera_q_.begin());
    std::copy(camera_t, camera_t + kTranslationSize, camera_t_.begin());
    std::copy(target_q, target_q + kQuaternionSize, target_q_.begin());
    std::copy(target_t, target_t + kTranslationSize, target_t_.begin());
    std::copy(intrinsics, intrinsics + kIntrinsicsSize, intrinsics_.begin());
  }

  /// The cost function, with `view`'s residual count (caller owns it).
  static Cost* Create(const ViewReprojectionResidual& view, const double* camera_q,
                      const double* camera_t, const double* target_q, const double* target_t,
                      const double* intrinsics) {
    return new Cost(
        new ViewResidualOfCorrection(view, camera_q, camera_t, target_q, target_t, intrinsics),
        view.residualCount());
  }

  template <typename T>
  bool operator()(const T* correction, T* residual) const {
    const auto cq = cast<T>(camera_q_);
    const auto ct = cast<T>(camera_t_);
    const auto tq = cast<T>(target_q_);
    const auto tt = cast<T>(target_t_);
    const auto k = cast<T>(intrinsics_);
    return view_(cq.data(), ct.data(), tq.data(), tt.data(), correction, k.data(), residual);
  }

 private:
  template <typename T, std::size_t N>
  static std::array<T, N> cast(const std::array<double, N>& values) {
    std::array<T, N> out;
    for (std::size_t i = 0; i < N; ++i) out[i] = T(values[i]);
    return out;
  }

  const ViewReprojectionResidual& view_;
  std::array<double, kQuaternionSize> camera_q_{};
  std::array<double, kTranslationSize> camera_t_{};
  std::array<double, kQuaternionSize> target_q_{};
  std::array<double, kTranslationSize> target_t_{};
  std::array<double, kIntrinsicsSize> intrinsics_{};
};

/// Prior on a per-sample robot pose correction: the recorded pose is a measurement with noise
/// sigma_rad (rotation, per axis) and sigma_mm (translation, per axis), so the residual is
/// diag(inverse sigmas) * correction, a ceres::NormalPrior (analytic Jacobian) about zero. A zero
/// inverse sigma yields a zero residual (used when that part of the correction is held fixed).
inline ceres::NormalPrior* poseCorrectionPrior(double inverse_sigma_rad, double inverse_sigma_mm) {
  Eigen::VectorXd inverse_sigma(kCorrectionSize);
  inverse_sigma << Eigen::Vector3d::Constant(inverse_sigma_rad),
      Eigen::Vector3d::Constant(inverse_sigma_mm);
  const ceres::Matrix a = inverse_sigma.asDiagonal();
  return new ceres::NormalPrior(a, ceres::Vector::Zero(kCorrectionSize));
}

/// The correction as a transform D (see the file comment).
inline geometry::Transform correctionTransform(const double* correction) {
  return geometry::makeTransform(
      geometry::fromRotationVector(Eigen::Vector3d(correction[0], correction[1], correction[2])),
      Eigen::Vector3d(correction[3], correction[4], correction[5]));
}

/// The correction's six numbers (see the file comment) of a transform D.
inline std::array<double, kCorrectionSize> correctionOf(const geometry::Transform& d) {
  const Eigen::Vector3d w = geometry::rotationVector(d.linear());
  return {w.x(), w.y(), w.z(), d.translation().x(), d.translation().y(), d.translation().z()};
}

}  // namespace pickcell::calibration
