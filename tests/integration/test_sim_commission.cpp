// The whole commissioning from the PLC, end to end: the real pickcelld on a copy of the shipped
// simulated cell, commissioned by `pickcell-sim-plc --commission` (captures at the suggested
// poses, solve, accept, checks, teach_grasp, picks), then restarted: it must come up with the
// accepted calibration and the taught grasp, and still pick the truth.
#include <gtest/gtest.h>

#include <iostream>

#include "daemon_harness.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::integration {
namespace {

constexpr auto kStart = milliseconds(20000);
constexpr auto kCommission = milliseconds(80000);
constexpr double kMaxPickErrorMm = 0.5;
constexpr double kMaxCalibrationErrorMm = 0.2;
constexpr double kMaxCalibrationErrorDeg = 0.02;

// Every "<prefix> <mm> mm, <deg> deg" of the tool's output: {mm, deg} per line.
std::vector<std::pair<double, double>> errorsAfter(const std::string& out,
                                                   const std::string& prefix) {
  std::vector<std::pair<double, double>> errors;
  const std::regex line(prefix + R"(\s+([0-9.]+) mm, ([0-9.]+) deg)");
  for (auto it = std::sregex_iterator(out.begin(), out.end(), line); it != std::sregex_iterator();
       ++it) {
    errors.emplace_back(std::stod((*it)[1]), std::stod((*it)[2]));
  }
  return errors;
}

int countOf(const std::string& out, const std::string& text) {
  int n = 0;
  for (std::size_t at = out.find(text); at != std::string::npos; at = out.find(text, at + 1)) ++n;
  return n;
}

// The lines worth a look in the test log (the measured numbers).
void printSummaryLines(const std::string& out) {
  std::istringstream lines(out);
  for (std::string l; std::getline(lines, l);) {
    if (l.rfind("capture ", 0) != 0) std::cout << "  | " << l << "\n";
  }
}

TEST(SimCommission, ThePlcCommissionsTheSimCellAndARestartKeepsTheResult) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  {
    Process daemon(daemonArgs(config_file), dir / "daemon.log");
    const auto start = Clock::now();
    // 30 of the plan's 60 poses keep the test short on two cores; still well within the limits.
    Process tool({PICKCELL_SIM_PLC_BINARY, "--commission", "--config", config_file.string(),
                  "--port", std::to_string(port), "--captures", "30", "--cycles", "5"},
                 dir / "tool.log");
    const std::optional<int> code = tool.wait(kCommission);
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    const std::string out = tool.log();
    std::cout << "commissioning took " << seconds << " s\n";
    printSummaryLines(out);
    ASSERT_EQ(code, 0) << out << "\n" << daemon.log();

    EXPECT_NE(out.find("clear_samples: success"), std::string::npos) << out;
    EXPECT_EQ(countOf(out, ", sample "), 30) << out;
    EXPECT_NE(out.find("solve done in"), std::string::npos) << out;
    EXPECT_NE(out.find(": verdict ok,"), std::string::npos) << out;
    EXPECT_NE(out.find("accept: success (0)"), std::string::npos) << out;
    EXPECT_EQ(countOf(out, "drift_warning 0"), 3) << out;
    EXPECT_NE(out.find("teach_grasp job 1 at sim pose"), std::string::npos) << out;
    EXPECT_NE(out.find("5 of 5 cycles good"), std::string::npos) << out;
    EXPECT_NE(out.find("commissioning good"), std::string::npos) << out;

    const auto picks = errorsAfter(out, "  error");
    ASSERT_EQ(picks.size(), 5u) << out;
    for (const auto& [mm, deg] : picks) EXPECT_LT(mm, kMaxPickErrorMm) << out;
    const auto calibration = errorsAfter(out, "base_T_camera error");
    ASSERT_EQ(calibration.size(), 1u) << out;
    EXPECT_LT(calibration[0].first, kMaxCalibrationErrorMm) << out;
    EXPECT_LT(calibration[0].second, kMaxCalibrationErrorDeg) << out;
    EXPECT_TRUE(fs::exists(dir / "state" / "calibration.yaml"));
    EXPECT_TRUE(fs::exists(dir / "state" / "grasps.yaml"));

    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
  }

  // Restarted, it serves what the PLC accepted and taught, not the configuration's files.
  Process daemon(daemonArgs(config_file), dir / "daemon-restart.log");
  Plc plc(port);
  ASSERT_TRUE(plc.connect(kStart)) << daemon.log();
  ASSERT_TRUE(plc.waitForState(cell::CellState::kReady, kStart)) << daemon.log();
  const std::string log = daemon.log();
  EXPECT_NE(log.find("accepted calibration " + (dir / "state" / "calibration.yaml").string()),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("job 1: taught grasp from"), std::string::npos) << log;
  EXPECT_EQ(plc.reg(cell::reg::kCalibrationSource),
            static_cast<std::uint16_t>(cell::CalibrationSource::kStateDirectory));
  const auto r = plc.waitForResult(
      plc.sendRequest(static_cast<std::uint16_t>(cell::Command::kLocateAndPick), 1),
      milliseconds(10000));
  ASSERT_TRUE(r) << daemon.log();
  ASSERT_EQ(r->code, cell::ResultCode::kSuccess) << daemon.log();
  // The truth has the configured grasp: a copy of the cell without state does not read the
  // taught one.
  ScratchDir fresh;
  const service::DaemonConfig configured =
      service::loadDaemonConfig(copyShippedSimCell(fresh.path(), port));
  const Match m = nearestTruth(r->setpoint, service::simulatedSetpoints(configured, 1));
  EXPECT_LT(m.mm, kMaxPickErrorMm) << "sim pose " << m.index;
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

}  // namespace
}  // namespace pickcell::integration
