// Signals to the real pickcelld: none of them ends it silently, SIGHUP reloads a configuration
// that loads and refuses one that does not (test_reload.cpp has the rest of it), and SIGTERM
// during a cycle still lets the PLC read that cycle's answer before the server closes.
#include <gtest/gtest.h>

#include <csignal>
#include <memory>
#include <string>

#include "daemon_harness.hpp"

namespace pickcell::integration {
namespace {

constexpr auto kStart = milliseconds(20000);
constexpr auto kCycle = milliseconds(10000);

std::uint16_t locate(Plc& plc) {
  return plc.sendRequest(static_cast<std::uint16_t>(cell::Command::kLocateAndPick), 1);
}

/// Waits until the daemon's log contains `text`.
bool logShows(const Process& daemon, const std::string& text, milliseconds timeout = kCycle) {
  return waitForLog(daemon, text, timeout);
}

// The shipped simulated cell's daemon, ready, with a PLC connected.
class Signals : public ::testing::Test {
 protected:
  bool startReady() {
    config_file = copyShippedSimCell(dir.path(), port);
    daemon = std::make_unique<Process>(daemonArgs(config_file), dir / "daemon.log");
    return plc.connect(kStart) && plc.waitForState(cell::CellState::kReady, kStart);
  }

  ScratchDir dir;
  const int port = freePort();
  fs::path config_file;
  std::unique_ptr<Process> daemon;
  Plc plc{port};
};

TEST_F(Signals, HupUsr1Usr2AreHandledAndTheCellKeepsPicking) {
  ASSERT_TRUE(startReady()) << daemon->log();

  daemon->signal(SIGHUP);
  EXPECT_TRUE(logShows(*daemon, "SIGHUP: configuration " + config_file.string() + " loads"))
      << daemon->log();
  EXPECT_TRUE(logShows(*daemon, "SIGHUP: applied between cycles: calibration " +
                                    (dir / "sim-calibration.yaml").string() + " unchanged"))
      << daemon->log();
  // A broken file on disk is refused; the running configuration stays in service.
  const std::string good = readText(config_file);
  writeText(config_file, good + "\nnot_a_key: 1\n");
  daemon->signal(SIGHUP);
  EXPECT_TRUE(logShows(*daemon, "SIGHUP: configuration on disk refused")) << daemon->log();
  EXPECT_TRUE(logShows(*daemon, "not_a_key")) << daemon->log();
  daemon->signal(SIGUSR1);
  EXPECT_TRUE(logShows(*daemon, "status: ready, heartbeat")) << daemon->log();
  daemon->signal(SIGUSR2);
  EXPECT_TRUE(logShows(*daemon, "ignored")) << daemon->log();

  ASSERT_TRUE(daemon->running()) << daemon->log();
  const auto r = plc.waitForResult(locate(plc), kCycle);
  ASSERT_TRUE(r) << daemon->log();
  EXPECT_EQ(r->code, cell::ResultCode::kSuccess);
  daemon->signal(SIGQUIT);  // stops like SIGTERM, with a log line, exit 0
  EXPECT_EQ(daemon->wait(milliseconds(10000)), 0) << daemon->log();
  EXPECT_NE(daemon->log().find("pickcelld stopped"), std::string::npos) << daemon->log();
}

// SIGTERM lands while a pick runs: the PLC polling every 2 ms must still get that pick's answer,
// because the server keeps answering reads until the result was read (at most 2 s).
TEST_F(Signals, SigtermDuringACycleStillHandsOverItsResult) {
  ASSERT_TRUE(startReady()) << daemon->log();
  const std::uint16_t id = locate(plc);
  ASSERT_NE(id, 0);
  // Signal once the cycle has begun (state busy): the render and detection take 100+ ms.
  bool busy = false;
  for (const auto deadline = Clock::now() + kCycle; !busy && Clock::now() < deadline;) {
    busy = plc.state() == cell::CellState::kBusy;
    if (plc.reg(cell::reg::kResponseId) == id) break;
  }
  EXPECT_TRUE(busy) << "the cycle ended before it was seen busy";
  daemon->signal(SIGTERM);
  const auto r = plc.waitForResult(id, kCycle);
  ASSERT_TRUE(r) << "the answer of the request in flight was never readable\n" << daemon->log();
  EXPECT_EQ(r->code, cell::ResultCode::kSuccess) << daemon->log();
  EXPECT_EQ(daemon->wait(milliseconds(10000)), 0) << daemon->log();
  EXPECT_EQ(daemon->log().find("last result unread"), std::string::npos) << daemon->log();
}

}  // namespace
}  // namespace pickcell::integration
