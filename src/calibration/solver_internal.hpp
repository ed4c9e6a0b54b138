// Internals of calibrate(): per-view start poses and the joint Ceres problem. Not a public
// contract; tests use it to check the pieces.
#pragma once

#include <atomic>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calibration/cost_functions.hpp"
#include "calibration/covariance.hpp"
#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration::internal {

/// One usable sample, with its correspondences resolved.
struct View {
  int input_index = 0;
  std::string name;
  geometry::Transform base_T_flange = geometry::Transform::Identity();  ///< recorded
  std::vector<Eigen::Vector3d> object_points;
  std::vector<Eigen::Vector2d> image_points;
  geometry::Transform camera_T_target = geometry::Transform::Identity();  ///< by PnP
};

/// camera_T_target of every view by planar PnP (IPPE, then Levenberg-Marquardt). False with a
/// reason when a view fails.
bool estimateViewPoses(const vision::CameraIntrinsics& camera, std::vector<View>* views,
                       std::string* failure);

/// Intrinsics from the views alone (cv::calibrateCamera, Zhang's method) and the view poses that
/// come with them. `width`/`height` from `nominal`.
bool estimateIntrinsics(const vision::CameraIntrinsics& nominal, bool refine_k3,
                        std::vector<View>* views, vision::CameraIntrinsics* camera,
                        std::string* failure);

/// Noise levels of the two kinds of measurement. A zero robot sigma holds that part of the
/// recorded pose exact (its correction fixed at zero).
struct NoiseModel {
  double pixel_sigma = 0.1;
  double robot_sigma_mm = 0.1;
  double robot_sigma_rad = 0;
};

struct SolveInfo {
  bool converged = false;
  int iterations = 0;
  std::string message;
};

/// Per-view statistics at the current estimate.
struct ViewStats {
  double sum_squared_px = 0;  ///< sum of squared residual components, pixels^2
  double max_px = 0;          ///< largest point distance, pixels
  int points = 0;
  /// Information of this view's pixels about its pose correction (J^T J of the sigma-weighted
  /// residuals, 6x6); filled only when requested.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  double rms() const { return points > 0 ? std::sqrt(sum_squared_px / points) : 0.0; }
};

/// Covariance of robot_T_camera and robot_T_target, each in PoseCovariance's order and units.
struct HandEyeCovariance {
  PoseCovariance robot_T_camera = PoseCovariance::Zero();
  PoseCovariance robot_T_target = PoseCovariance::Zero();
};

/// The errors-in-variables bundle: hand-eye unknowns, intrinsics and one pose correction per view.
class Bundle {
 public:
  /// `circle_radius_mm`: Options::circle_radius_mm (0: point features).
  Bundle(Mount mount, const std::vector<View>& views, const vision::CameraIntrinsics& camera,
         const geometry::Transform& robot_T_camera, const geometry::Transform& robot_T_target,
         double circle_radius_mm);

  struct Settings {
    NoiseModel noise;
    bool intrinsics_free = false;
    bool refine_k3 = false;
    bool robust = false;  ///< Cauchy loss on the pose priors, Huber on pixels
    int threads = 1;
    int max_iterations = 100;
    /// Relative cost change that ends a solve; loose for intermediate solves.
    double function_tolerance = 1e-10;
    /// Levenberg-Marquardt's starting trust region (Ceres' default 1e4). A solve that starts
    /// near its optimum (warm start) should start large: the default damping then costs several
    /// iterations of slowly growing steps before the Gauss-Newton step is taken.
    double initial_trust_region_radius = 1e4;
    const std::atomic<bool>* cancel = nullptr;  ///< Options::cancel: abort at the next iteration
  };

  /// Solves for everything over the views with active[i] true, starting from the current state.
  SolveInfo solve(const std::vector<char>& active, const Settings& settings);
  /// Solves only view i's correction from its pixels alone, everything else held: the pose
  /// error an excluded view implies.
  SolveInfo solveCorrection(int view, const Settings& settings);
  /// Covariance of the two hand-eye transforms over the views with active[i] true, at the
  /// current state; false if it is unavailable (singular).
  bool covariance(const std::vector<char>& active, const Settings& settings,
                  HandEyeCovariance* out) const;

  ViewStats stats(int view, const NoiseModel& noise, bool with_information) const;
  /// Initialises every correction to the one the view's PnP pose implies.
  void setImpliedCorrections();

  geometry::Transform robotTCamera() const;
  geometry::Transform robotTTarget() const;
  vision::CameraIntrinsics camera() const;
  const std::array<double, 6>& correction(int view) const {
    return corrections_[static_cast<std::size_t>(view)];
  }
  int size() const { return static_cast<int>(views_.size()); }

 private:
  bool addReducedInformation(std::size_t view, const NoiseModel& noise,
                             const std::vector<int>& free_intrinsics,
                             Eigen::MatrixXd* information) const;

  /// A view's pixel residuals (caller owns the cost).
  ViewReprojectionResidual::Cost* viewCost(const View& view, double pixel_sigma) const;

  Mount mount_;
  double circle_radius_mm_;
  const std::vector<View>& views_;
  int width_;
  int height_;
  std::array<double, 4> camera_q_{};  // w x y z
  std::array<double, 3> camera_t_{};
  std::array<double, 4> target_q_{};
  std::array<double, 3> target_t_{};
  std::array<double, vision::kIntrinsicParameterCount> intrinsics_{};
  std::vector<std::array<double, 6>> corrections_;
};

/// Indices of the intrinsics the bundle refines (none when they are held fixed).
std::vector<int> freeIntrinsics(const Bundle::Settings& settings);

// Outlier flagging and noise levels (solver_noise.cpp).

/// Per view: its correction's Mahalanobis norm, its reprojection RMS and whether it is flagged.
struct Flagging {
  std::vector<double> chi;  ///< Mahalanobis norm of each view's correction
  std::vector<double> rms;
  std::vector<char> outlier;
};

/// Mahalanobis norm (6 dof) of a correction under the robot noise levels.
double correctionChi(const std::array<double, 6>& correction, const NoiseModel& noise);
/// Flags views whose correction is beyond `limit` sigmas, or whose reprojection RMS is beyond
/// `limit` times the median over the `reference` views; at most a fifth of all views.
Flagging flagViews(const Bundle& bundle, const std::vector<char>& reference,
                   const NoiseModel& noise, double limit);
/// Robust (median-based) robot noise levels from the corrections of all views.
NoiseModel robustNoise(const Bundle& bundle, const NoiseModel& given);
/// Noise levels by variance components over the active views, `free_intrinsics` refined.
NoiseModel estimateNoise(const Bundle& bundle, const std::vector<char>& active,
                         const NoiseModel& noise, int free_intrinsics);
/// The largest relative change of a noise level from `a` to `b`.
double relativeChange(const NoiseModel& a, const NoiseModel& b);

}  // namespace pickcell::calibration::internal
