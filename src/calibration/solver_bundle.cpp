// The joint Ceres problem over every detected point of every sample (errors-in-variables).
#include <memory>
#include <mutex>

#include <Eigen/Cholesky>

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <glog/logging.h>

#include "calibration/closed_form.hpp"
#include "calibration/cost_functions.hpp"
#include "calibration/solver_internal.hpp"

namespace pickcell::calibration::internal {
namespace {

using ViewCost = ViewReprojectionResidual::Cost;


void storeTransform(const geometry::Transform& t, std::array<double, 4>* q,
                    std::array<double, 3>* translation) {
  const Eigen::Quaterniond quaternion(t.linear());
  *q = {quaternion.w(), quaternion.x(), quaternion.y(), quaternion.z()};
  *translation = {t.translation().x(), t.translation().y(), t.translation().z()};
}

geometry::Transform loadTransform(const std::array<double, 4>& q,
                                  const std::array<double, 3>& translation) {
  const Eigen::Quaterniond quaternion(q[0], q[1], q[2], q[3]);
  return geometry::makeTransform(quaternion.normalized().toRotationMatrix(),
                                 Eigen::Vector3d(translation[0], translation[1], translation[2]));
}

/// Everything a ceres::Problem borrows, so that it outlives the problem.
struct ProblemParts {
  ceres::QuaternionManifold quaternion;
  std::unique_ptr<ceres::Manifold> intrinsics_manifold;
  std::unique_ptr<ceres::Manifold> correction_manifold;
  std::unique_ptr<ceres::LossFunction> prior_loss;
  std::unique_ptr<ceres::LossFunction> pixel_loss;
};

ceres::Problem::Options problemOptions() {
  ceres::Problem::Options options;
  options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  return options;
}

bool correctionFree(const NoiseModel& noise) {
  return noise.robot_sigma_mm > 0 || noise.robot_sigma_rad > 0;
}

}  // namespace

Bundle::Bundle(Mount mount, const std::vector<View>& views, const vision::CameraIntrinsics& camera,
               const geometry::Transform& robot_T_camera, const geometry::Transform& robot_T_target,
               double circle_radius_mm)
    : mount_(mount),
      circle_radius_mm_(circle_radius_mm),
      views_(views),
      width_(camera.width),
      height_(camera.height),
      intrinsics_(camera.parameters()),
      corrections_(views.size(), std::array<double, 6>{}) {
  storeTransform(robot_T_camera, &camera_q_, &camera_t_);
  storeTransform(robot_T_target, &target_q_, &target_t_);
}

ViewReprojectionResidual::Cost* Bundle::viewCost(const View& view, double pixel_sigma) const {
  return ViewReprojectionResidual::Create(
      mount_ == Mount::kEyeInHand,
      mount_ == Mount::kEyeToHand ? view.base_T_flange : view.base_T_flange.inverse(),
      view.object_points, view.image_points, pixel_sigma, circle_radius_mm_);
}

void Bundle::setImpliedCorrections() {
  const geometry::Transform x = robotTCamera();
  const geometry::Transform y = robotTTarget();
  for (std::size_t i = 0; i < views_.size(); ++i) {
    corrections_[i] = correctionOf(
        impliedCorrection(mount_, views_[i].base_T_flange, x, y, views_[i].camera_T_target));
  }
}

geometry::Transform Bundle::robotTCamera() const {
  return loadTransform(camera_q_, camera_t_);
}
geometry::Transform Bundle::robotTTarget() const {
  return loadTransform(target_q_, target_t_);
}
vision::CameraIntrinsics Bundle::camera() const {
  return vision::CameraIntrinsics::fromParameters(intrinsics_, width_, height_, true);
}

namespace {

/// Adds view i's residuals; returns the correction block.
double* addView(ceres::Problem* problem, ProblemParts* parts, ViewCost* view_cost,
                const NoiseModel& noise, double* camera_q, double* camera_t, double* target_q,
                double* target_t, double* intrinsics, double* correction) {
  // Parts held exact are exactly zero, whatever the start values were.
  for (int k = 0; k < 3; ++k) {
    if (noise.robot_sigma_rad <= 0) correction[k] = 0;
    if (noise.robot_sigma_mm <= 0) correction[3 + k] = 0;
  }
  problem->AddResidualBlock(view_cost, parts->pixel_loss.get(),
                            camera_q, camera_t, target_q, target_t, correction, intrinsics);
  if (correctionFree(noise)) {
    const double inverse_rad = noise.robot_sigma_rad > 0 ? 1.0 / noise.robot_sigma_rad : 0.0;
    const double inverse_mm = noise.robot_sigma_mm > 0 ? 1.0 / noise.robot_sigma_mm : 0.0;
    problem->AddResidualBlock(poseCorrectionPrior(inverse_rad, inverse_mm), parts->prior_loss.get(),
                              correction);
    if (parts->correction_manifold) {
      problem->SetManifold(correction, parts->correction_manifold.get());
    }
  } else {
    problem->SetParameterBlockConstant(correction);
  }
  return correction;
}

void prepareParts(ProblemParts* parts, const Bundle::Settings& settings) {
  if (settings.robust) {
    // Pose priors: Cauchy, so that a grossly wrong recorded pose loses its pull entirely.
    // Pixels: Huber well above the noise, only against broken detections.
    parts->prior_loss = std::make_unique<ceres::CauchyLoss>(3.0);
    parts->pixel_loss = std::make_unique<ceres::HuberLoss>(5.0);
  }
  std::vector<int> fixed_intrinsics;
  if (!settings.refine_k3) fixed_intrinsics.push_back(kK3);
  if (settings.intrinsics_free && !fixed_intrinsics.empty()) {
    parts->intrinsics_manifold =
        std::make_unique<ceres::SubsetManifold>(kIntrinsicsSize, fixed_intrinsics);
  }
  std::vector<int> fixed_correction;
  for (int k = 0; k < 3; ++k) {
    if (settings.noise.robot_sigma_rad <= 0) fixed_correction.push_back(k);
  }
  for (int k = 3; k < 6; ++k) {
    if (settings.noise.robot_sigma_mm <= 0) fixed_correction.push_back(k);
  }
  if (correctionFree(settings.noise) && !fixed_correction.empty()) {
    parts->correction_manifold =
        std::make_unique<ceres::SubsetManifold>(kCorrectionSize, fixed_correction);
  }
}

ceres::Solver::Options solverOptions(const Bundle::Settings& settings) {
  ceres::Solver::Options options;
  options.linear_solver_type =
      correctionFree(settings.noise) ? ceres::DENSE_SCHUR : ceres::DENSE_QR;
  options.max_num_iterations = settings.max_iterations;
  options.num_threads = settings.threads;
  options.function_tolerance = settings.function_tolerance;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-10;
  options.logging_type = ceres::SILENT;
  options.initial_trust_region_radius = settings.initial_trust_region_radius;
  return options;
}

// Ends a solve early when the caller cancels (Options::cancel).
class CancelCallback : public ceres::IterationCallback {
 public:
  explicit CancelCallback(const std::atomic<bool>* cancel) : cancel_(cancel) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    return cancel_ != nullptr && cancel_->load() ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }

 private:
  const std::atomic<bool>* cancel_;
};

SolveInfo runSolver(ceres::Problem* problem, ceres::Solver::Options options,
                    const std::atomic<bool>* cancel) {
  CancelCallback callback(cancel);
  if (cancel != nullptr) options.callbacks.push_back(&callback);
  ceres::Solver::Summary summary;
  ceres::Solve(options, problem, &summary);
  SolveInfo info;
  info.iterations = static_cast<int>(summary.iterations.size());
  info.converged = summary.termination_type == ceres::CONVERGENCE;
  info.message = summary.message;
  return info;
}

}  // namespace

SolveInfo Bundle::solve(const std::vector<char>& active, const Settings& settings) {
  ProblemParts parts;
  prepareParts(&parts, settings);
  ceres::Problem problem(problemOptions());
  auto options = solverOptions(settings);
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (std::size_t i = 0; i < views_.size(); ++i) {
    if (!active[i]) continue;
    double* c = addView(&problem, &parts, viewCost(views_[i], settings.noise.pixel_sigma),
                        settings.noise, camera_q_.data(),
                        camera_t_.data(), target_q_.data(), target_t_.data(), intrinsics_.data(),
                        corrections_[i].data());
    ordering->AddElementToGroup(c, 0);
  }
  if (problem.NumResidualBlocks() == 0) return {};
  problem.SetManifold(camera_q_.data(), &parts.quaternion);
  problem.SetManifold(target_q_.data(), &parts.quaternion);
  if (!settings.intrinsics_free) {
    problem.SetParameterBlockConstant(intrinsics_.data());
  } else if (parts.intrinsics_manifold) {
    problem.SetManifold(intrinsics_.data(), parts.intrinsics_manifold.get());
  }
  if (options.linear_solver_type == ceres::DENSE_SCHUR) {
    // Corrections first: each touches one view only, so they are eliminated per view and the
    // reduced system is the ~20 shared unknowns.
    for (double* block : {camera_q_.data(), camera_t_.data(), target_q_.data(), target_t_.data(),
                          intrinsics_.data()}) {
      ordering->AddElementToGroup(block, 1);
    }
    options.linear_solver_ordering = ordering;
  }
  return runSolver(&problem, options, settings.cancel);
}

SolveInfo Bundle::solveCorrection(int view, const Settings& settings) {
  // Pixels only, no prior: the pose the image alone implies, so that a grossly wrong recorded
  // pose is reported at its full size rather than shrunk towards the record.
  if (!correctionFree(settings.noise)) return {true, 0, "correction held fixed"};
  ProblemParts parts;
  Settings plain = settings;
  plain.robust = false;
  prepareParts(&parts, plain);
  ceres::Problem problem(problemOptions());
  auto& c = corrections_[static_cast<std::size_t>(view)];
  const View& v = views_[static_cast<std::size_t>(view)];
  for (int k = 0; k < 3; ++k) {
    if (plain.noise.robot_sigma_rad <= 0) c[static_cast<std::size_t>(k)] = 0;
    if (plain.noise.robot_sigma_mm <= 0) c[static_cast<std::size_t>(3 + k)] = 0;
  }
  problem.AddResidualBlock(viewCost(v, plain.noise.pixel_sigma), nullptr,
                           camera_q_.data(), camera_t_.data(), target_q_.data(), target_t_.data(),
                           c.data(), intrinsics_.data());
  if (parts.correction_manifold) problem.SetManifold(c.data(), parts.correction_manifold.get());
  for (double* block : {camera_q_.data(), camera_t_.data(), target_q_.data(), target_t_.data(),
                        intrinsics_.data()}) {
    problem.SetParameterBlockConstant(block);
  }
  auto options = solverOptions(plain);
  options.linear_solver_type = ceres::DENSE_QR;
  options.num_threads = 1;
  options.function_tolerance = 1e-10;
  return runSolver(&problem, options, settings.cancel);
}

std::vector<int> freeIntrinsics(const Bundle::Settings& settings) {
  std::vector<int> free;
  if (!settings.intrinsics_free) return free;
  for (int k = 0; k < kIntrinsicsSize; ++k) {
    if (k != kK3 || settings.refine_k3) free.push_back(k);
  }
  return free;
}

namespace {

/// Tangent coordinates of the shared unknowns, in this order: camera rotation, camera
/// translation, target rotation, target translation (3 each), then the free intrinsics.
constexpr int kCameraTangent = 0;
constexpr int kTargetTangent = 6;
constexpr int kHandEyeTangentSize = 12;

/// One transform's block of the shared covariance, as a PoseCovariance: translation first, and
/// the quaternion tangent scaled to a rotation vector (ceres::QuaternionManifold's tangent delta
/// rotates by 2 |delta|, on the left). Scaling by powers of two is exact.
PoseCovariance poseBlock(const Eigen::MatrixXd& covariance, int offset) {
  const int r = offset;
  const int t = offset + 3;
  PoseCovariance out;
  out.topLeftCorner<3, 3>() = covariance.block<3, 3>(t, t);
  out.topRightCorner<3, 3>() = 2.0 * covariance.block<3, 3>(t, r);
  out.bottomLeftCorner<3, 3>() = 2.0 * covariance.block<3, 3>(r, t);
  out.bottomRightCorner<3, 3>() = 4.0 * covariance.block<3, 3>(r, r);
  return out;
}

}  // namespace

bool Bundle::covariance(const std::vector<char>& active, const Settings& settings,
                        HandEyeCovariance* out) const {
  // Covariance of the shared unknowns by the Schur complement of the per-view corrections:
  // S = sum_i (H_gg,i - H_gc,i A_i^-1 H_cg,i), A_i = H_cc,i + P_i, all in tangent coordinates
  // (rotation vectors for the quaternions, the free intrinsics, the free correction parts).
  // Far cheaper than a general sparse covariance, and exact for this block structure.
  const std::vector<int> free_intrinsics = freeIntrinsics(settings);
  const int m = kHandEyeTangentSize + static_cast<int>(free_intrinsics.size());
  Eigen::MatrixXd schur = Eigen::MatrixXd::Zero(m, m);
  for (std::size_t i = 0; i < views_.size(); ++i) {
    if (active[i] && !addReducedInformation(i, settings.noise, free_intrinsics, &schur)) {
      return false;
    }
  }
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(schur);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
  const Eigen::MatrixXd shared_covariance = ldlt.solve(Eigen::MatrixXd::Identity(m, m));
  if (!shared_covariance.allFinite()) return false;
  out->robot_T_camera = poseBlock(shared_covariance, kCameraTangent);
  out->robot_T_target = poseBlock(shared_covariance, kTargetTangent);
  return true;
}

bool Bundle::addReducedInformation(std::size_t view, const NoiseModel& noise,
                                   const std::vector<int>& free_intrinsics,
                                   Eigen::MatrixXd* schur) const {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const std::unique_ptr<ViewCost> cost(viewCost(views_[view], noise.pixel_sigma));
  const int rows = cost->num_residuals();
  RowMajor j_cq(rows, kQuaternionSize), j_ct(rows, kTranslationSize), j_tq(rows, kQuaternionSize),
      j_tt(rows, kTranslationSize), j_c(rows, kCorrectionSize), j_k(rows, kIntrinsicsSize);
  double* jacobians[] = {j_cq.data(), j_ct.data(), j_tq.data(),
                         j_tt.data(), j_c.data(),  j_k.data()};
  const double* parameters[] = {camera_q_.data(), camera_t_.data(),          target_q_.data(),
                                target_t_.data(), corrections_[view].data(), intrinsics_.data()};
  std::vector<double> residual(static_cast<std::size_t>(rows));
  if (!cost->Evaluate(parameters, residual.data(), jacobians)) return false;
  Eigen::Matrix<double, kQuaternionSize, 3, Eigen::RowMajor> camera_plus, target_plus;
  const ceres::QuaternionManifold quaternion;
  quaternion.PlusJacobian(camera_q_.data(), camera_plus.data());
  quaternion.PlusJacobian(target_q_.data(), target_plus.data());
  Eigen::MatrixXd j_g(rows, schur->rows());
  j_g.middleCols(kCameraTangent, 3) = j_cq * camera_plus;
  j_g.middleCols(kCameraTangent + 3, 3) = j_ct;
  j_g.middleCols(kTargetTangent, 3) = j_tq * target_plus;
  j_g.middleCols(kTargetTangent + 3, 3) = j_tt;
  for (std::size_t k = 0; k < free_intrinsics.size(); ++k) {
    j_g.col(kHandEyeTangentSize + static_cast<int>(k)) = j_k.col(free_intrinsics[k]);
  }
  *schur += j_g.transpose() * j_g;
  // The free correction parts, with their prior information 1 / sigma^2.
  std::vector<int> free_correction;
  for (int k = 0; k < kCorrectionSize; ++k) {
    if ((k < 3 ? noise.robot_sigma_rad : noise.robot_sigma_mm) > 0) free_correction.push_back(k);
  }
  const int nc = static_cast<int>(free_correction.size());
  if (nc == 0) return true;
  Eigen::MatrixXd j_corr(rows, nc);
  Eigen::VectorXd prior(nc);
  for (int k = 0; k < nc; ++k) {
    const int c = free_correction[static_cast<std::size_t>(k)];
    j_corr.col(k) = j_c.col(c);
    const double sigma = c < 3 ? noise.robot_sigma_rad : noise.robot_sigma_mm;
    prior(k) = 1.0 / (sigma * sigma);
  }
  Eigen::MatrixXd a = j_corr.transpose() * j_corr;
  a.diagonal() += prior;
  const Eigen::MatrixXd h_gc = j_g.transpose() * j_corr;
  *schur -= h_gc * a.ldlt().solve(h_gc.transpose());
  return true;
}

ViewStats Bundle::stats(int view_index, const NoiseModel& noise, bool with_information) const {
  const View& view = views_[static_cast<std::size_t>(view_index)];
  const std::unique_ptr<ViewCost> cost(viewCost(view, noise.pixel_sigma));
  const double* parameters[] = {camera_q_.data(),
                                camera_t_.data(),
                                target_q_.data(),
                                target_t_.data(),
                                corrections_[static_cast<std::size_t>(view_index)].data(),
                                intrinsics_.data()};
  const int rows = cost->num_residuals();
  std::vector<double> residual(static_cast<std::size_t>(rows));
  Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> jacobian(rows, 6);
  if (with_information) {
    // Only the correction's columns are needed: differentiate with respect to it alone.
    const std::unique_ptr<ViewResidualOfCorrection::Cost> correction_cost(
        ViewResidualOfCorrection::Create(cost->functor(), camera_q_.data(), camera_t_.data(),
                                         target_q_.data(), target_t_.data(), intrinsics_.data()));
    double* jacobians[] = {jacobian.data()};
    correction_cost->Evaluate(&parameters[4], residual.data(), jacobians);
  } else {
    cost->Evaluate(parameters, residual.data(), nullptr);
  }
  ViewStats s;
  s.points = rows / 2;
  for (int p = 0; p < s.points; ++p) {
    const double dx = residual[static_cast<std::size_t>(2 * p)] * noise.pixel_sigma;
    const double dy = residual[static_cast<std::size_t>(2 * p + 1)] * noise.pixel_sigma;
    s.sum_squared_px += dx * dx + dy * dy;
    s.max_px = std::max(s.max_px, std::sqrt(dx * dx + dy * dy));
  }
  if (with_information) s.information = jacobian.transpose() * jacobian;
  return s;
}

}  // namespace pickcell::calibration::internal

namespace pickcell::calibration {

void quietSolverLog() {
  static std::once_flag once;  // glog's flag is process-wide; so is setting it
  std::call_once(once, [] { FLAGS_minloglevel = google::GLOG_FATAL; });
}

}  // namespace pickcell::calibration
