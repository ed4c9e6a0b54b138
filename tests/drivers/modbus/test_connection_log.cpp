// The Modbus server's connection log under a storm of real TCP connects on loopback: a few lines
// and a counted summary instead of a line per event, the summary's numbers equal to what the
// server counted, and an allow-listed PLC's connect logged in the middle of a storm from many
// other addresses (the whole 127/8 is loopback on Linux, so each source address is real).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "modbus/modbus_server.hpp"

namespace pickcell::drivers {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// Every line the server logs, as the daemon's log callback would get them.
class LogLines {
 public:
  std::function<void(const std::string&)> sink() {
    return [this](const std::string& line) {
      const std::lock_guard lock(mutex_);
      lines_.push_back(line);
    };
  }
  std::vector<std::string> lines() const {
    const std::lock_guard lock(mutex_);
    return lines_;
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> lines_;
};

// Connects from `source` (a loopback address) and closes at once; false if connect failed.
bool connectAndClose(std::uint16_t port, const char* source) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in local{};
  local.sin_family = AF_INET;
  inet_pton(AF_INET, source, &local.sin_addr);
  sockaddr_in server{};
  server.sin_family = AF_INET;
  server.sin_port = htons(port);
  inet_pton(AF_INET, "127.0.0.1", &server.sin_addr);
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof(local)) == 0 &&
                  ::connect(fd, reinterpret_cast<sockaddr*>(&server), sizeof(server)) == 0;
  ::close(fd);
  return ok;
}

std::uint64_t answered(const ModbusServer& server) {
  const ModbusServerStats s = server.stats();
  return s.connections_accepted + s.rejected_not_allowed + s.rejected_too_many;
}

// Keeps at most a few connects waiting in the server's small listen backlog, so none waits for a
// SYN retransmission (1 s) and the storm stays fast.
void waitForBacklog(const ModbusServer& server, std::uint64_t sent) {
  const auto deadline = Clock::now() + milliseconds(2000);
  while (answered(server) + 4 < sent && Clock::now() < deadline) std::this_thread::yield();
}

template <typename Pred>
bool eventually(Pred pred, milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(milliseconds(10));
  }
  return pred();
}

// What the lines say: individual events per kind, and the summaries' totals per kind.
struct Tally {
  std::uint64_t connected = 0, closed = 0, refused = 0;  // individual lines
  std::uint64_t summarised = 0;                          // sum of the summaries' totals
  std::uint64_t summarised_connected = 0, summarised_closed = 0, summarised_refused = 0;
  std::uint64_t evicted = 0, summarised_evicted = 0;  // of the closes
  int summaries = 0;
  std::uint64_t other = 0;
};

// The sum of every "<n> <word>..." in a summary's counts; "closed" sums "closed by peer",
// "closed idle_timeout", ... (parsed by hand: <regex> trips GCC 12's -Wmaybe-uninitialized under
// the ASan build, which compiles this file).
std::uint64_t kindCount(const std::string& kinds, const std::string& word) {
  std::uint64_t n = 0;
  for (std::size_t at = 0; at < kinds.size();) {
    const std::size_t end = std::min(kinds.find(", ", at), kinds.size());
    const std::string item = kinds.substr(at, end - at);
    const std::size_t space = item.find(' ');
    if (space != std::string::npos && space > 0) {
      const std::string kind = item.substr(space + 1);
      if (kind == word || kind.rfind(word + " ", 0) == 0) n += std::stoull(item.substr(0, space));
    }
    at = end + 2;
  }
  return n;
}

// "<N> more client connection events not logged over X.Y s (<kinds>) from ...": N and kinds.
std::optional<std::pair<std::uint64_t, std::string>> summaryOf(const std::string& line) {
  const std::string marker = " more client connection events not logged over ";
  const std::size_t at = line.find(marker);
  if (at == std::string::npos || at == 0) return std::nullopt;
  for (std::size_t i = 0; i < at; ++i) {
    if (line[i] < '0' || line[i] > '9') return std::nullopt;
  }
  const std::size_t open = line.find(" s (", at + marker.size());
  const std::size_t close = open == std::string::npos ? open : line.find(") from ", open);
  if (close == std::string::npos) return std::nullopt;
  return std::pair{std::stoull(line.substr(0, at)), line.substr(open + 4, close - open - 4)};
}

Tally tally(const std::vector<std::string>& lines) {
  Tally t;
  for (const auto& line : lines) {
    if (const auto summary = summaryOf(line)) {
      const std::string& kinds = summary->second;
      ++t.summaries;
      t.summarised += summary->first;
      t.summarised_connected += kindCount(kinds, "connected");
      // An eviction is a close too (its own line says "closed: no request ... slot given").
      t.summarised_closed += kindCount(kinds, "closed") + kindCount(kinds, "evicted");
      t.summarised_refused += kindCount(kinds, "refused");
      t.summarised_evicted += kindCount(kinds, "evicted");
    } else if (line.ends_with(" connected")) {
      ++t.connected;
    } else if (line.find(" closed: ") != std::string::npos) {
      ++t.closed;
      if (line.find(" slot given to ") != std::string::npos) ++t.evicted;
    } else if (line.find(" refused: ") != std::string::npos) {
      ++t.refused;
    } else {
      ++t.other;
    }
  }
  return t;
}

TEST(ModbusConnectionLog, AStormOf2000ConnectsLogsAFewLinesAndACountedSummary) {
  cell::RegisterBank bank;
  LogLines log;
  ModbusServerConfig config;
  config.port = 0;
  config.log = log.sink();  // the shipped rate limit: 10 events per address per 10 s, 20 in all
  ModbusServer server(config, bank);
  server.start();
  const auto started = Clock::now();
  constexpr int kConnects = 2000;
  for (int i = 0; i < kConnects; ++i) {
    ASSERT_TRUE(connectAndClose(server.port(), "127.0.0.1")) << "connect " << i;
    waitForBacklog(server, static_cast<std::uint64_t>(i) + 1);
  }
  const auto storm = Clock::now() - started;
  ASSERT_TRUE(eventually([&] { return answered(server) == kConnects; }, milliseconds(5000)));
  ASSERT_TRUE(eventually([&] { return server.stats().clients_now == 0; }, milliseconds(5000)));
  // The storm is over: the summary comes within the quiet time (1 s), before any stop.
  ASSERT_TRUE(eventually([&] { return tally(log.lines()).summaries > 0; }, milliseconds(3000)))
      << "no summary line after the storm";
  server.stop();

  const std::vector<std::string> lines = log.lines();
  const Tally t = tally(lines);
  const ModbusServerStats stats = server.stats();
  std::string all;
  for (const auto& line : lines) all += line + "\n";
  std::cout << "storm of " << kConnects << " connects in "
            << std::chrono::duration_cast<milliseconds>(storm).count() << " ms: " << lines.size()
            << " log lines (" << t.summaries << " summaries), " << stats.connections_accepted
            << " accepted, " << stats.rejected_too_many << " refused (max_clients)\n";
  EXPECT_LT(lines.size(), 50u) << all;
  EXPECT_EQ(t.other, 0u) << all;
  // Each event is either a line of its own or counted in a summary: nothing lost, nothing twice.
  EXPECT_EQ(t.connected + t.summarised_connected, stats.connections_accepted) << all;
  EXPECT_EQ(t.closed + t.summarised_closed, stats.connections_accepted) << all;
  EXPECT_EQ(t.refused + t.summarised_refused, stats.rejected_too_many) << all;
  EXPECT_EQ(t.evicted + t.summarised_evicted, stats.evicted) << all;
  EXPECT_EQ(t.summarised, t.summarised_connected + t.summarised_closed + t.summarised_refused);
  EXPECT_EQ(stats.connections_accepted + stats.rejected_too_many,
            static_cast<std::uint64_t>(kConnects));
  // Within one 10 s window exactly the first 10 events have lines of their own.
  if (storm < std::chrono::seconds(9)) {
    EXPECT_EQ(t.connected + t.closed + t.refused, 10u) << all;
  }
  EXPECT_NE(all.find("from 1 address: 127.0.0.1 ("), std::string::npos) << all;
}

TEST(ModbusConnectionLog, TheAllowListedPlcIsLoggedInAStormFromManyAddresses) {
  cell::RegisterBank bank;
  LogLines log;
  ModbusServerConfig config;
  config.port = 0;
  config.allowed_clients = {"127.0.0.9"};
  config.log = log.sink();
  ModbusServer server(config, bank);
  server.start();
  constexpr int kSources = 20;
  constexpr int kPerSource = 40;
  std::uint64_t sent = 0;
  for (int round = 0; round < kPerSource; ++round) {
    for (int s = 0; s < kSources; ++s) {
      const std::string source = "127.0.0." + std::to_string(10 + s);
      ASSERT_TRUE(connectAndClose(server.port(), source.c_str()));
      waitForBacklog(server, ++sent);
    }
    if (round == kPerSource / 2) {  // the PLC reconnects in the middle of the storm
      ASSERT_TRUE(connectAndClose(server.port(), "127.0.0.9"));
      waitForBacklog(server, ++sent);
    }
  }
  ASSERT_TRUE(eventually([&] { return answered(server) == sent; }, milliseconds(5000)));
  ASSERT_TRUE(eventually([&] { return server.stats().clients_now == 0; }, milliseconds(5000)));
  server.stop();

  const std::vector<std::string> lines = log.lines();
  std::string all;
  for (const auto& line : lines) all += line + "\n";
  const Tally t = tally(lines);
  const ModbusServerStats stats = server.stats();
  EXPECT_EQ(stats.rejected_not_allowed, static_cast<std::uint64_t>(kSources * kPerSource));
  EXPECT_EQ(stats.connections_accepted, 1u);
  // The PLC's own events, each on a line of its own although 20 other addresses storm.
  EXPECT_NE(all.find("client 127.0.0.9:"), std::string::npos) << all;
  EXPECT_EQ(t.connected, 1u) << all;
  EXPECT_EQ(t.closed, 1u) << all;
  // The storm: the first 20 refusals (the burst all other addresses share), the rest counted.
  EXPECT_EQ(t.refused, 20u) << all;
  EXPECT_EQ(t.refused + t.summarised_refused, stats.rejected_not_allowed) << all;
  EXPECT_NE(all.find(" refused not allowed) from 20 addresses: "), std::string::npos) << all;
  EXPECT_LT(lines.size(), 30u) << all;
}

}  // namespace
}  // namespace pickcell::drivers
