// The one workspace validator (the daemon's YAML keys and rules), the setpoint check against a
// workspace, and the pick chain of the research report's eq. (3).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "cell/pick_chain.hpp"
#include "cell/workspace.hpp"
#include "geometry/transform.hpp"
#include "io/errors.hpp"

namespace pickcell::cell {
namespace {

using geometry::degToRad;
using geometry::makeTransform;
using geometry::Transform;

std::string problemKey(const Workspace& workspace) {
  const auto problem = workspaceProblem(workspace);
  return problem ? problem->key() : "(accepted)";
}

TEST(Workspace, DefaultsAreValid) {
  EXPECT_EQ(problemKey(Workspace{}), "(accepted)");
  EXPECT_NO_THROW(validate(Workspace{}));
}

TEST(Workspace, BoxRulesNameMinOrMax) {
  Workspace w;
  w.min_mm.y() = w.max_mm.y();  // empty on one axis
  EXPECT_EQ(problemKey(w), "workspace.max");
  EXPECT_NE(workspaceProblem(w)->reason.find("greater than 'min'"), std::string::npos);
  EXPECT_NE(workspaceProblem(w)->reason.find("axis y"), std::string::npos);
  w = Workspace{};
  w.max_mm.z() = w.min_mm.z() - 1;
  EXPECT_EQ(problemKey(w), "workspace.max");
  w = Workspace{};
  w.min_mm.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(problemKey(w), "workspace.min");
  w = Workspace{};
  w.max_mm.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(problemKey(w), "workspace.max");
}

TEST(Workspace, TiltMustBeAboveZeroAndAtMost180) {
  Workspace w;
  for (const double bad : {0.0, -1.0, 180.5, std::numeric_limits<double>::quiet_NaN()}) {
    w.max_tilt_deg = bad;
    EXPECT_EQ(problemKey(w), "workspace.max_tilt_deg") << bad;
  }
  w.max_tilt_deg = 0;
  EXPECT_NE(workspaceProblem(w)->reason.find("0 < deg <= 180"), std::string::npos);
  for (const double good : {0.001, 45.0, 180.0}) {
    w.max_tilt_deg = good;
    EXPECT_EQ(problemKey(w), "(accepted)") << good;
  }
}

TEST(Workspace, ToolDownMustBeAFiniteNonZeroDirection) {
  Workspace w;
  w.tool_down = Eigen::Vector3d::Zero();
  EXPECT_EQ(problemKey(w), "workspace.tool_down");
  w.tool_down = Eigen::Vector3d(0, std::numeric_limits<double>::quiet_NaN(), -1);
  EXPECT_EQ(problemKey(w), "workspace.tool_down");
  w.tool_down = Eigen::Vector3d(0, 0, 7);  // any length
  EXPECT_EQ(problemKey(w), "(accepted)");
}

TEST(Workspace, ValidateThrowsInputErrorWithFileAndKey) {
  Workspace w;
  w.max_tilt_deg = 0;
  try {
    validate(w, "/etc/pickcell/pickcelld.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "workspace.max_tilt_deg");
    EXPECT_EQ(e.file(), "/etc/pickcell/pickcelld.yaml");
    EXPECT_NE(std::string(e.what()).find("0 < deg <= 180"), std::string::npos) << e.what();
  }
}

TEST(Workspace, SetpointInsideTheBoxAndWithinTheTilt) {
  Workspace w;
  w.min_mm = Eigen::Vector3d(0, 0, 0);
  w.max_mm = Eigen::Vector3d(100, 100, 100);
  w.max_tilt_deg = 10;
  const geometry::Matrix3 down = geometry::rotX(degToRad(180));
  EXPECT_FALSE(checkSetpoint(w, makeTransform(down, Eigen::Vector3d(50, 50, 50))));
  EXPECT_FALSE(checkSetpoint(w, makeTransform(down, Eigen::Vector3d(100, 0, 100))))
      << "bounds included";

  const auto outside = checkSetpoint(w, makeTransform(down, Eigen::Vector3d(50, 50, 100.5)));
  ASSERT_TRUE(outside);
  EXPECT_EQ(outside->code, ResultCode::kOutsideWorkspace);
  EXPECT_NE(outside->detail.find("outside the box"), std::string::npos) << outside->detail;

  const geometry::Matrix3 tilted = geometry::rotX(degToRad(180 + 12));
  const auto tilt = checkSetpoint(w, makeTransform(tilted, Eigen::Vector3d(50, 50, 50)));
  ASSERT_TRUE(tilt);
  EXPECT_EQ(tilt->code, ResultCode::kTiltLimit);
  EXPECT_NE(tilt->detail.find("12.0 deg"), std::string::npos) << tilt->detail;
  w.tool_down = Eigen::Vector3d(0, 0, -3);  // the direction counts, not the length
  EXPECT_EQ(checkSetpoint(w, makeTransform(tilted, Eigen::Vector3d(50, 50, 50)))->code,
            ResultCode::kTiltLimit);
  w.max_tilt_deg = 12.5;
  EXPECT_FALSE(checkSetpoint(w, makeTransform(tilted, Eigen::Vector3d(50, 50, 50))));
}

TEST(PickChain, FlangeTargetIsTheReportsEquationThree) {
  // G_RH = G_RC G_CW G_WH with three distinct, non-commuting poses.
  const Transform base_T_camera =
      makeTransform(geometry::rotZ(degToRad(90)) * geometry::rotX(degToRad(-120)),
                    Eigen::Vector3d(300, 900, 1200));
  const Transform camera_T_work = makeTransform(
      geometry::rotY(degToRad(15)) * geometry::rotX(degToRad(-10)), Eigen::Vector3d(40, -30, 800));
  const Transform work_T_flange =
      makeTransform(geometry::rotX(degToRad(180)), Eigen::Vector3d(60, 45, -60));
  const Transform base_T_flange = flangeTarget(base_T_camera, camera_T_work, work_T_flange);
  const Transform expected(base_T_camera.matrix() * camera_T_work.matrix() *
                           work_T_flange.matrix());
  EXPECT_TRUE(base_T_flange.isApprox(expected, 1e-12));
  // A point on the work target maps to the same base point either way round.
  const Eigen::Vector3d in_flange(1, 2, 3);
  EXPECT_TRUE((base_T_flange * in_flange)
                  .isApprox(base_T_camera * (camera_T_work * (work_T_flange * in_flange)), 1e-9));
  EXPECT_FALSE(
      base_T_flange.isApprox(flangeTarget(camera_T_work, base_T_camera, work_T_flange), 1e-6))
      << "the order matters";
}

}  // namespace
}  // namespace pickcell::cell
