// The systemd side: the unit file passes `systemd-analyze verify` and is rated at most 1.5 by
// `systemd-analyze security`, and the daemon speaks the notify protocol to a NOTIFY_SOCKET this
// test listens on, as systemd would.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <atomic>
#include <mutex>

#include "daemon_harness.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::integration {
namespace {

TEST(Systemd, UnitFilePassesSystemdAnalyzeVerify) {
  if (std::system("systemd-analyze --version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "systemd-analyze not available";
  }
  ScratchDir dir;
  // verify requires ExecStart's binary to exist: point it at the built one.
  std::string unit = readText(fs::path(PICKCELL_SOURCE_DIR) / "systemd/pickcelld.service");
  ASSERT_NE(unit.find("ExecStart=/usr/bin/pickcelld --config /etc/pickcell/pickcelld.yaml"),
            std::string::npos);
  unit = std::regex_replace(unit, std::regex("ExecStart=/usr/bin/pickcelld"),
                            std::string("ExecStart=") + PICKCELLD_BINARY);
  writeText(dir / "pickcelld.service", unit);
  const std::string command = "systemd-analyze verify --man=no " +
                              (dir / "pickcelld.service").string() + " > " +
                              (dir / "verify.log").string() + " 2>&1";
  const int status = std::system(command.c_str());
  const std::string output = readText(dir / "verify.log");
  EXPECT_EQ(status, 0) << output;
  // Unknown keys and bad values are only warnings for verify: there must be none.
  EXPECT_EQ(output.find("pickcelld.service"), std::string::npos) << output;

  // And it does catch a broken unit (the check can fail).
  writeText(dir / "broken.service",
            std::regex_replace(unit, std::regex("Type=notify"), "Type=notify\nWatchdgSec=3"));
  // It fails on the broken unit; what it says is what counts here.
  [[maybe_unused]] const int verify_status =
      std::system(("systemd-analyze verify --man=no " + (dir / "broken.service").string() + " > " +
                   (dir / "broken.log").string() + " 2>&1")
                      .c_str());
  EXPECT_NE(readText(dir / "broken.log").find("Unknown key"), std::string::npos);
}

// The unit as the README promises it, tied to the daemon's own default for state_directory.
TEST(Systemd, UnitRetriesForeverAndKeepsStateInItsStateDirectory) {
  const std::string unit = readText(fs::path(PICKCELL_SOURCE_DIR) / "systemd/pickcelld.service");
  for (const std::string line :
       {"Type=notify", "Restart=on-failure", "RestartPreventExitStatus=2",
        // A camera that comes up late: no lock-out after StartLimitBurst quick failures.
        "StartLimitIntervalSec=0", "StateDirectory=pickcell", "DeviceAllow=char-usb_device rw"}) {
    EXPECT_NE(unit.find("\n" + line + "\n"), std::string::npos) << line;
  }
  EXPECT_EQ(unit.find("StartLimitBurst="), std::string::npos);
  EXPECT_EQ(service::DaemonConfig{}.state_directory, fs::path("/var/lib/pickcell"));
}

// `systemd-analyze security --offline=yes` on a unit file: the overall exposure, or nullopt
// when this systemd-analyze cannot compute it (older than systemd 250, no --offline).
std::optional<double> exposureOf(const fs::path& unit_file, const fs::path& log) {
  // It exits non-zero above its own threshold; the number printed is what counts here.
  [[maybe_unused]] const int status = std::system(
      ("systemd-analyze security --offline=yes " + unit_file.string() + " > " + log.string() +
       " 2>&1")
          .c_str());
  std::smatch match;
  const std::string output = readText(log);
  if (!std::regex_search(output, match,
                         std::regex("Overall exposure level for [^:]+: ([0-9]+\\.[0-9]+)"))) {
    return std::nullopt;
  }
  return std::stod(match[1].str());
}

TEST(Systemd, SecurityExposureAtMostOnePointFive) {
  if (std::system("systemd-analyze --version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "systemd-analyze not available";
  }
  ScratchDir dir;
  std::string unit = readText(fs::path(PICKCELL_SOURCE_DIR) / "systemd/pickcelld.service");
  unit = std::regex_replace(unit, std::regex("ExecStart=/usr/bin/pickcelld"),
                            std::string("ExecStart=") + PICKCELLD_BINARY);
  writeText(dir / "pickcelld.service", unit);
  const auto exposure = exposureOf(dir / "pickcelld.service", dir / "security.log");
  if (!exposure) {
    GTEST_SKIP() << "systemd-analyze cannot rate a unit offline: " << readText(dir / "security.log");
  }
  EXPECT_LE(*exposure, 1.5) << readText(dir / "security.log");

  // The check can fail: without the private /dev and the narrower system-call filter the same
  // unit is rated above the limit.
  std::string weaker = std::regex_replace(unit, std::regex("\nPrivateDevices=yes"),
                                          "\nPrivateDevices=no");
  weaker = std::regex_replace(weaker, std::regex("\nSystemCallFilter=~[^\n]*"), "");
  writeText(dir / "weaker.service", weaker);
  const auto weaker_exposure = exposureOf(dir / "weaker.service", dir / "weaker.log");
  ASSERT_TRUE(weaker_exposure) << readText(dir / "weaker.log");
  EXPECT_GT(*weaker_exposure, 1.5) << readText(dir / "weaker.log");
}

// Receives datagrams on an AF_UNIX socket, like systemd's notify socket.
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof(addr.sun_path), "%s", path.c_str());
    ok_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
    timeval tv{0, 50000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    reader_ = std::thread([this] { loop(); });
  }
  ~NotifySocket() {
    stop_ = true;
    reader_.join();
    ::close(fd_);
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;
  bool ok() const { return ok_; }

  struct Message {
    Clock::time_point at;
    std::string text;
  };
  std::vector<Message> messages() const {
    const std::lock_guard lock(mutex_);
    return messages_;
  }
  /// Waits for a datagram containing `line`; returns its index.
  std::optional<std::size_t> waitFor(const std::string& line, milliseconds timeout,
                                     std::size_t from = 0) const {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      {
        const std::lock_guard lock(mutex_);
        for (std::size_t i = from; i < messages_.size(); ++i) {
          if (messages_[i].text.find(line) != std::string::npos) return i;
        }
      }
      if (Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(milliseconds(2));
    }
  }

 private:
  void loop() {
    char buffer[4096];
    while (!stop_) {
      const ssize_t n = ::recv(fd_, buffer, sizeof(buffer), 0);
      if (n <= 0) continue;
      const std::lock_guard lock(mutex_);
      messages_.push_back({Clock::now(), std::string(buffer, static_cast<std::size_t>(n))});
    }
  }

  fs::path path_;
  int fd_ = -1;
  bool ok_ = false;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  std::vector<Message> messages_;
  std::thread reader_;
};

TEST(Systemd, NotifyProtocolReadyStatusWatchdogStopping) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  NotifySocket notify(dir / "notify.sock");
  ASSERT_TRUE(notify.ok());
  // Watchdog timeout 400 ms: the service must ping well within it.
  Process daemon(daemonArgs(config_file), dir / "daemon.log",
                 {"NOTIFY_SOCKET=" + (dir / "notify.sock").string(), "WATCHDOG_USEC=400000"});

  const auto ready = notify.waitFor("READY=1", milliseconds(20000));
  ASSERT_TRUE(ready) << daemon.log();
  // READY=1 means the Modbus port accepts connections now, with nothing retried.
  {
    Plc plc(port);
    ASSERT_TRUE(plc.connect()) << "READY=1 before the port accepted connections";
    EXPECT_NE(plc.reg(cell::reg::kMapVersion), 0xDEAD);
  }
  // No STOPPING or error before ready; a STATUS= line about booting/ready.
  EXPECT_TRUE(notify.waitFor("STATUS=ready", milliseconds(10000))) << daemon.log();
  EXPECT_TRUE(notify.waitFor("STATUS=booting", milliseconds(0)));

  // WATCHDOG=1 keeps coming, at least every 200 ms (half the timeout).
  std::this_thread::sleep_for(milliseconds(1000));
  std::vector<Clock::time_point> pings;
  for (const auto& m : notify.messages()) {
    if (m.text == "WATCHDOG=1") pings.push_back(m.at);
  }
  ASSERT_GE(pings.size(), 5u);
  for (std::size_t i = 1; i < pings.size(); ++i) {
    EXPECT_LT(pings[i] - pings[i - 1], milliseconds(200));
  }
  EXPECT_FALSE(notify.waitFor("STOPPING=1", milliseconds(0)));

  const std::size_t before_stop = notify.messages().size();
  daemon.signal(SIGTERM);
  EXPECT_TRUE(notify.waitFor("STOPPING=1", milliseconds(10000), before_stop)) << daemon.log();
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

TEST(Systemd, WithoutWatchdogNoPingsAndConfigErrorReportsStatus) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path bad = copyShippedSimCell(dir.path(), port, "max_clients: 8", "max_clients: 0");
  NotifySocket notify(dir / "notify.sock");
  ASSERT_TRUE(notify.ok());
  Process daemon(daemonArgs(bad), dir / "daemon.log",
                 {"NOTIFY_SOCKET=" + (dir / "notify.sock").string()});
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 2) << daemon.log();
  EXPECT_TRUE(notify.waitFor("STATUS=configuration error", milliseconds(2000)));
  EXPECT_FALSE(notify.waitFor("READY=1", milliseconds(0)));
  EXPECT_FALSE(notify.waitFor("WATCHDOG=1", milliseconds(0)));
}

}  // namespace
}  // namespace pickcell::integration
