// StatusFeed, what pickcelld's hooks feed the status page with: a real RegisterBank for state,
// fault and heartbeat, the controller's status lines and answered requests, the calibration
// changes of accept, rollback and reload, and the server it opens (or does not).
#include <gtest/gtest.h>

#include <sstream>

#include "calibration/verdict.hpp"
#include "service/status_feed.hpp"
#include "status_fixture.hpp"

namespace pickcell::service {
namespace {

cell::CycleOutcome answered(cell::Command command, cell::ResultCode code, std::uint32_t ms) {
  cell::CycleOutcome o;
  o.result.command = static_cast<std::uint16_t>(command);
  o.result.code = code;
  o.result.cycle_time_ms = ms;
  o.published = true;
  return o;
}

cell::CellCalibration calibrationFile(const std::string& file, double sigma_mm) {
  cell::CellCalibration c;
  c.file = file;
  c.sigma_mm = sigma_mm;
  c.sigma_deg = 0.002;
  return c;
}

TEST(StatusFeed, ReadsStateFaultAndHeartbeatFromTheRegisters) {
  cell::RegisterBank bank;
  StatusFeed feed(bank, [] { return 3; });
  bank.publishState(cell::CellState::kFault, cell::ResultCode::kCameraFault);
  for (int i = 0; i < 5; ++i) bank.tickHeartbeat();
  feed.onStatus(cell::CellState::kFault, "fault: camera_fault: grab timed out after 2000 ms");
  StatusSnapshot s = feed.snapshot();
  EXPECT_EQ(s.state, cell::CellState::kFault);
  EXPECT_EQ(s.fault, cell::ResultCode::kCameraFault);
  EXPECT_EQ(s.fault_reason, "grab timed out after 2000 ms");
  EXPECT_EQ(s.heartbeat, 5);
  EXPECT_EQ(s.modbus_clients, 3);

  feed.onStatus(cell::CellState::kReady, "ready: 2 jobs, camera sim");
  bank.publishState(cell::CellState::kReady);
  s = feed.snapshot();
  EXPECT_EQ(s.state, cell::CellState::kReady);
  EXPECT_EQ(s.fault, cell::ResultCode::kSuccess);
  EXPECT_TRUE(s.fault_reason.empty());
}

TEST(StatusFeed, AFaultWithoutDetailHasNoReason) {
  cell::RegisterBank bank;
  StatusFeed feed(bank, {});
  bank.publishState(cell::CellState::kFault, cell::ResultCode::kCalibrationMissing);
  feed.onStatus(cell::CellState::kFault, "fault: calibration_missing");
  EXPECT_TRUE(feed.snapshot().fault_reason.empty());
  EXPECT_EQ(feed.snapshot().modbus_clients, 0);
}

TEST(StatusFeed, CountsEveryAnswerAndTimesPicksOnly) {
  cell::RegisterBank bank;
  StatusFeed feed(bank, {});
  feed.onCycleDone(answered(cell::Command::kLocateAndPick, cell::ResultCode::kSuccess, 40), {},
                   0xFFFF);
  feed.onCycleDone(answered(cell::Command::kLocateAndPick, cell::ResultCode::kTargetNotFound, 60),
                   {}, 0xFFFF);
  feed.onCycleDone(answered(cell::Command::kLocateAndPick, cell::ResultCode::kBusy, 0), {}, 0xFFFF);
  feed.onCycleDone(answered(cell::Command::kSolve, cell::ResultCode::kSuccess, 1), {}, 0xFFFF);
  const StatusSnapshot s = feed.snapshot();
  EXPECT_EQ(s.counts.at("success"), 2u);
  EXPECT_EQ(s.counts.at("target_not_found"), 1u);
  EXPECT_EQ(s.counts.at("busy"), 1u);
  EXPECT_EQ(s.window_cycles, 2u);  // the two picks that ran
  EXPECT_EQ(s.p50_ms, 40.0);
  EXPECT_EQ(s.p99_ms, 60.0);
}

TEST(StatusFeed, AcceptTakesTheSolvesVerdictRollbackAndReloadDoNotInventOne) {
  cell::RegisterBank bank;
  StatusFeed feed(bank, {});
  EXPECT_FALSE(feed.snapshot().calibration.active);
  const auto accepted = calibrationFile("/state/calibration.yaml", 0.08);
  feed.onCycleDone(answered(cell::Command::kAcceptOverride, cell::ResultCode::kSuccess, 5),
                   accepted,
                   static_cast<std::uint16_t>(calibration::Verdict::kInsufficientRotation));
  CalibrationStatus c = feed.snapshot().calibration;
  EXPECT_TRUE(c.active);
  EXPECT_EQ(c.verdict, "insufficient_rotation");  // accepted with the override (command 9)
  EXPECT_EQ(c.sigma_mm, 0.08);
  EXPECT_EQ(c.file, "/state/calibration.yaml");

  feed.reloadCalibration(accepted);  // SIGHUP, the same calibration
  EXPECT_EQ(feed.snapshot().calibration.verdict, "insufficient_rotation");
  feed.reloadCalibration(calibrationFile("/etc/pickcell/other.yaml", 0.1));
  EXPECT_EQ(feed.snapshot().calibration.verdict, "");
  EXPECT_EQ(feed.snapshot().calibration.file, "/etc/pickcell/other.yaml");

  feed.onCycleDone(answered(cell::Command::kAccept, cell::ResultCode::kVerdictNotOk, 5),
                   calibrationFile("/never.yaml", 1), 0);
  EXPECT_EQ(feed.snapshot().calibration.file, "/etc/pickcell/other.yaml");  // refused: no change
  feed.onCycleDone(answered(cell::Command::kRollback, cell::ResultCode::kSuccess, 5), accepted, 0);
  EXPECT_EQ(feed.snapshot().calibration.file, "/state/calibration.yaml");
  EXPECT_EQ(feed.snapshot().calibration.verdict, "");
}

TEST(StatusFeed, RecordsComeFromTheirSource) {
  cell::RegisterBank bank;
  StatusFeed feed(bank, {});
  EXPECT_EQ(feed.snapshot().records_dropped, 0u);
  feed.setRecordsSource([] {
    RecordsStatus r;
    r.dropped = 4;
    r.last_image = "00000012";
    r.last_overlay = "00000012.overlay";
    r.last_failures = {"00000011.overlay"};
    return r;
  });
  feed.setVersion("0.1.0");
  const StatusSnapshot s = feed.snapshot();
  EXPECT_EQ(s.records_dropped, 4u);
  EXPECT_EQ(s.last_overlay, "00000012.overlay");
  EXPECT_EQ(s.last_failures, std::vector<std::string>{"00000011.overlay"});
  EXPECT_EQ(s.version, "0.1.0");
}

TEST(StatusFeed, VerdictNamesFollowTheRegister) {
  EXPECT_EQ(verdictText(0), "ok");
  EXPECT_EQ(verdictText(6), "failed");
  EXPECT_EQ(verdictText(0xFFFF), "");
}

TEST(StatusFeed, PortZeroOpensNoServerAndAPortInUseIsLoggedNotThrown) {
  testing::StatusFixture f;
  cell::RegisterBank bank;
  StatusFeed feed(bank, {});
  std::ostringstream lines;
  Logger log(lines);
  StatusServerSettings off;
  off.port = 0;
  EXPECT_EQ(openStatusServer(off, feed, log), nullptr);
  EXPECT_NE(lines.str().find("status page: off (http.port 0)"), std::string::npos) << lines.str();

  auto& taken = f.start();
  StatusServerSettings same;
  same.port = taken.port();
  EXPECT_EQ(openStatusServer(same, feed, log), nullptr);
  EXPECT_NE(lines.str().find("status page off: key 'http.port': cannot listen on 127.0.0.1:"),
            std::string::npos)
      << lines.str();

  StatusServerSettings free_port;
  free_port.port = taken.port();
  taken.stop();
  const auto server = openStatusServer(free_port, feed, log);
  ASSERT_NE(server, nullptr);
  server->start();
  const auto r = testing::rawGet(server->port(), "/status.json");
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("\"state\": \"booting\""), std::string::npos) << r.body;
}

}  // namespace
}  // namespace pickcell::service
