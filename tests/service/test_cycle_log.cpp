// The journal line of each answered request: what the PLC was shown, and only that.
#include <gtest/gtest.h>

#include <string>

#include "cell/pick_cycle.hpp"
#include "service/cell_service.hpp"

namespace pickcell::service {
namespace {

cell::CycleOutcome successfulPick(bool published) {
  cell::CycleOutcome outcome;
  outcome.result.response_id = 16;
  outcome.result.command = static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
  outcome.result.job = 1;
  outcome.result.code = cell::ResultCode::kSuccess;
  outcome.result.carries_setpoint = true;
  outcome.result.base_T_flange = geometry::Transform::Identity();
  outcome.published = published;
  return outcome;
}

TEST(CycleLog, APublishedPickShowsItsSetpoint) {
  const std::string line =
      describeOutcome(successfulPick(true), geometry::PoseConvention::kXyzMmRpyDeg);
  EXPECT_NE(line.find("request 16 locate_and_pick job 1: success setpoint"), std::string::npos) << line;
  EXPECT_EQ(line.find("dropped"), std::string::npos) << line;
}

TEST(CycleLog, ASupersededResultIsLoggedAsDroppedWithoutItsSetpoint) {
  const std::string line =
      describeOutcome(successfulPick(false), geometry::PoseConvention::kXyzMmRpyDeg);
  EXPECT_NE(line.find("request 16 locate_and_pick job 1"), std::string::npos) << line;
  EXPECT_NE(line.find("dropped, never published (superseded by a newer request)"),
            std::string::npos)
      << line;
  EXPECT_EQ(line.find("setpoint"), std::string::npos) << line;
}

}  // namespace
}  // namespace pickcell::service
