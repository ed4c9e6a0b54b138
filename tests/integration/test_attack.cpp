// The real pickcelld under attack over TCP while a well-behaved PLC cycles picks and polls the
// result block every 5 ms: (a) idle connections holding every slot, (b) clients trickling a frame
// one byte at a time, (c) a storm of 2000 connects, (d) SIGTERM during a cycle. Whatever the
// others do, the PLC gets back in within 1 s after it reconnects, never reads a stale result (a
// result block that is not pending while its request runs) or a torn setpoint (one that is none
// of the scene's true setpoints), and reads the in-flight result before the server closes.
// The daemon's timeouts are scaled down (frame 300 ms, idle 3 s, eviction after 500 ms idle) so
// that the whole test takes about 15 s. It prints the PLC's read p50/p99/max and reconnect times.
#include <gtest/gtest.h>

#include <poll.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "daemon_harness.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::integration {
namespace {

constexpr int kMaxClients = 4;
constexpr auto kFrameTimeout = milliseconds(300);
constexpr auto kGetInWithin = milliseconds(1000);
constexpr auto kStart = milliseconds(20000);
constexpr auto kPoll = milliseconds(5);

double msSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

/// A plain TCP connection to the daemon, non-blocking after connect; -1 if refused.
int connectRaw(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    ::close(fd);
    return -1;
  }
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  return fd;
}

/// A connection attempt that does not wait for the handshake.
int connectNonBlocking(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  [[maybe_unused]] const int rc = ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  return fd;
}

/// How often `text` appears in the daemon's log.
int occurrences(const std::string& log, const std::string& text) {
  int n = 0;
  for (auto at = log.find(text); at != std::string::npos; at = log.find(text, at + 1)) ++n;
  return n;
}

// Events of one kind: their own lines plus the counts in the connection log's summaries
// ("... (12 connected, 5 evicted, 3 closed frame_timeout) from 1 address: ..."), since a storm
// from one address is logged as a summary after its first lines.
int eventCount(const std::string& log, const std::string& line_text, const std::string& kind) {
  int n = occurrences(log, line_text);
  const std::regex counted("(\\d+) " + kind + "[,)]");
  for (auto it = std::sregex_iterator(log.begin(), log.end(), counted);
       it != std::sregex_iterator(); ++it) {
    n += std::stoi((*it)[1]);
  }
  return n;
}

/// True once the server has closed (or reset) the connection.
bool closedByServer(int fd) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, 0) <= 0) return false;
  std::array<char, 256> sink{};
  const ssize_t n = ::recv(fd, sink.data(), sink.size(), MSG_DONTWAIT);
  return n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR);
}

/// Closes with a reset (no TIME_WAIT) when `reset`, else with a FIN.
void closeRaw(int fd, bool reset) {
  if (reset) {
    const linger l{1, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof(l));
  }
  ::close(fd);
}

// Clients that hold `count` connections, idle or sending one byte of an FC03 frame every
// `trickle_every`, and open a new one 200 ms after the server closes one.
class SlotHolders {
 public:
  SlotHolders(int port, int count, std::optional<milliseconds> trickle_every)
      : port_(port), trickle_every_(trickle_every), slots_(static_cast<std::size_t>(count)) {
    thread_ = std::thread([this] { run(); });
  }
  ~SlotHolders() {
    stop_ = true;
    thread_.join();
    for (const auto& s : slots_) {
      if (s.fd >= 0) closeRaw(s.fd, true);
    }
  }
  SlotHolders(const SlotHolders&) = delete;
  SlotHolders& operator=(const SlotHolders&) = delete;

  int connects() const { return connects_; }
  int closedByServerCount() const { return closed_; }
  int framesCompleted() const { return frames_completed_; }
  /// Longest time from a connection's first byte to the server closing it (trickle).
  double longestFrameMs() const { return longest_frame_ms_; }

 private:
  struct Slot {
    int fd = -1;
    std::size_t sent = 0;
    Clock::time_point opened, last_byte, retry_at;
  };

  void step(Slot& s) {
    const auto now = Clock::now();
    if (s.fd < 0) {
      if (now < s.retry_at) return;
      s = {connectRaw(port_), 0, now, now, now};
      ++connects_;
      return;
    }
    if (closedByServer(s.fd)) {
      ++closed_;
      if (s.sent > 0) longest_frame_ms_ = std::max(longest_frame_ms_.load(), msSince(s.opened));
      closeRaw(s.fd, false);
      s.fd = -1;
      s.retry_at = now + milliseconds(200);
      return;
    }
    if (trickle_every_ && now - s.last_byte >= *trickle_every_ && s.sent < kFrame.size()) {
      if (s.sent == 0) s.opened = now;  // the frame's first byte starts the server's clock
      if (::send(s.fd, &kFrame[s.sent], 1, MSG_NOSIGNAL) == 1) ++s.sent;
      s.last_byte = now;
      if (s.sent == kFrame.size()) ++frames_completed_;
    }
  }

  void run() {
    while (!stop_) {
      for (auto& s : slots_) step(s);
      std::this_thread::sleep_for(milliseconds(10));
    }
  }

  // FC03, 9 registers from 0 (the status block), transaction 7, unit 1.
  static constexpr std::array<char, 12> kFrame = {0, 7, 0, 0, 0, 6, 1, 3, 0, 0, 0, 9};
  const int port_;
  const std::optional<milliseconds> trickle_every_;
  std::vector<Slot> slots_;
  std::atomic<bool> stop_{false};
  std::atomic<int> connects_{0};
  std::atomic<int> closed_{0};
  std::atomic<int> frames_completed_{0};
  std::atomic<double> longest_frame_ms_{0};
  std::thread thread_;
};

// The well-behaved PLC: cycles locate requests for job 1 and polls the result block every 5 ms,
// reconnecting when its connection is lost (or when told to). Checks every read it makes.
class PollingPlc {
 public:
  PollingPlc(int port, std::vector<geometry::Transform> truth)
      : ctx_(modbus_new_tcp("127.0.0.1", port)), truth_(std::move(truth)) {
    modbus_set_response_timeout(ctx_, 2, 0);
  }
  ~PollingPlc() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  PollingPlc(const PollingPlc&) = delete;
  PollingPlc& operator=(const PollingPlc&) = delete;

  void start() {
    thread_ = std::thread([this] { run(); });
  }
  /// Requests still to send: -1 (the default) cycles without end.
  void setRequestsLeft(int n) { requests_left_ = n; }
  void setReconnect(bool on) { reconnect_ = on; }
  void setWatchState(bool on) { watch_state_ = on; }

  /// Closes the connection, waits `pause` (for others to take the slot), and measures the time
  /// from the first connect attempt to the first successful read.
  double reconnect(milliseconds pause, milliseconds timeout = milliseconds(5000)) {
    const int before = reconnects_;
    pause_ = pause;
    force_reconnect_ = true;
    const auto deadline = Clock::now() + timeout;
    while (reconnects_ == before && Clock::now() < deadline) std::this_thread::sleep_for(kPoll);
    const std::lock_guard lock(mutex_);
    return reconnects_ == before ? 1e9 : reconnect_ms_.back();
  }

  struct Report {
    std::vector<double> read_ms;
    std::vector<double> reconnect_ms;
    std::vector<std::string> violations;
    int results = 0;
    int lost_connections = 0;  ///< not asked for
    /// When a connection was lost without being asked for (the server closed it).
    std::uint16_t in_flight = 0;
    std::uint16_t last_answered = 0;
    bool saw_busy = false;
    std::optional<Clock::time_point> closed_at;
  };
  Report report() const {
    const std::lock_guard lock(mutex_);
    return {read_ms_,   reconnect_ms_,  violations_, results_,  lost_,
            in_flight_, last_answered_, saw_busy_,   closed_at_};
  }

 private:
  void violation(const std::string& what) {
    const std::lock_guard lock(mutex_);
    if (violations_.size() < 20) violations_.push_back(what);
  }

  bool connectAndRead() {
    std::array<std::uint16_t, 1> word{};
    return modbus_connect(ctx_) == 0 && modbus_read_registers(ctx_, 0, 1, word.data()) == 1;
  }

  void lose(bool asked) {
    modbus_close(ctx_);
    connected_ = false;
    lost_at_ = Clock::now() + (asked ? pause_.load() : milliseconds(0));
    const std::lock_guard lock(mutex_);
    if (asked) return;
    ++lost_;
    closed_at_ = lost_at_;
  }

  void checkBlock(const std::vector<std::uint16_t>& b) {
    const Plc::Result r = Plc::decode(b);
    if (in_flight_ == 0 || r.response_id != in_flight_) {
      // While a request runs its result block is blank: anything else is a stale answer.
      const bool blank = std::all_of(b.begin() + 2, b.end(), [](auto w) { return w == 0; });
      if (in_flight_ != 0 && (r.code != cell::ResultCode::kPending || !blank)) {
        violation("stale result block while request " + std::to_string(in_flight_) + " runs");
      }
      return;
    }
    const Match m = nearestTruth(r.setpoint, truth_);
    if (r.code != cell::ResultCode::kSuccess || m.mm > 0.5 || m.deg > 0.05) {
      violation("request " + std::to_string(in_flight_) + ": code " +
                std::to_string(static_cast<int>(r.code)) + ", setpoint " + std::to_string(m.mm) +
                " mm / " + std::to_string(m.deg) + " deg from the truth");
    }
    const std::lock_guard lock(mutex_);
    ++results_;
    last_answered_ = in_flight_;
    in_flight_ = 0;
  }

  // One poll: the result block (timed), the state when watched, and the next request.
  bool poll() {
    std::vector<std::uint16_t> block(cell::reg::kResultEnd - cell::reg::kResultBase);
    const auto t0 = Clock::now();
    const int n = static_cast<int>(block.size());
    if (modbus_read_registers(ctx_, cell::reg::kResultBase, n, block.data()) != n) return false;
    {
      const std::lock_guard lock(mutex_);
      read_ms_.push_back(msSince(t0));
    }
    checkBlock(block);
    if (watch_state_) {
      std::uint16_t state = 0;
      if (modbus_read_registers(ctx_, cell::reg::kState, 1, &state) != 1) return false;
      const std::lock_guard lock(mutex_);
      saw_busy_ = saw_busy_ ||
                  (in_flight_ != 0 && state == static_cast<std::uint16_t>(cell::CellState::kBusy));
    }
    if (in_flight_ == 0 && requests_left_ != 0) {
      if (requests_left_ > 0) --requests_left_;
      return sendRequest();
    }
    return true;
  }

  bool sendRequest() {
    const std::uint16_t id = static_cast<std::uint16_t>(next_id_++);
    std::vector<std::uint16_t> words = {1, 1};  // locate_and_pick, job 1
    for (double v : {400.0, 0.0, 500.0, 180.0, 0.0, 0.0}) {
      const cell::Words w = cell::encodeFloat32(static_cast<float>(v), cell::WordOrder::kAbcd);
      words.insert(words.end(), w.begin(), w.end());
    }
    words.push_back(id);
    const int n = static_cast<int>(words.size());
    if (modbus_write_registers(ctx_, cell::reg::kCommand, n, words.data()) != n) return false;
    const std::lock_guard lock(mutex_);
    in_flight_ = id;
    saw_busy_ = false;
    return true;
  }

  void reconnectStep() {
    if (!reconnect_ || Clock::now() < lost_at_) {
      std::this_thread::sleep_for(kPoll);
      return;
    }
    if (!connectAndRead()) {
      modbus_close(ctx_);
      std::this_thread::sleep_for(milliseconds(20));
      return;
    }
    connected_ = true;
    const std::lock_guard lock(mutex_);
    reconnect_ms_.push_back(msSince(lost_at_));
    ++reconnects_;
  }

  void run() {
    connected_ = connectAndRead();
    while (!stop_) {
      if (!connected_) {
        reconnectStep();
        continue;
      }
      if (force_reconnect_.exchange(false)) {
        lose(true);
        continue;
      }
      if (!poll()) lose(false);
      std::this_thread::sleep_for(kPoll);
    }
  }

  modbus_t* ctx_;
  const std::vector<geometry::Transform> truth_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, reconnect_{true}, watch_state_{false};
  std::atomic<int> requests_left_{-1};
  std::atomic<bool> force_reconnect_{false};
  std::atomic<milliseconds> pause_{milliseconds(0)};
  std::atomic<int> reconnects_{0};
  bool connected_ = false;
  Clock::time_point lost_at_;
  int next_id_ = 1;
  mutable std::mutex mutex_;
  std::vector<double> read_ms_, reconnect_ms_;
  std::vector<std::string> violations_;
  int results_ = 0;
  int lost_ = 0;
  std::uint16_t in_flight_ = 0;
  std::uint16_t last_answered_ = 0;
  bool saw_busy_ = false;
  std::optional<Clock::time_point> closed_at_;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

// `connects` connection attempts from 4 threads, in bursts of 25 non-blocking connects that are
// given 50 ms and then closed, half with a reset and half after 3 bytes of a frame. Returns the
// attempts that were accepted.
int storm(int port, int connects) {
  std::atomic<int> established{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&established, port, connects] {
      for (int burst = 0; burst < connects / 4 / 25; ++burst) {
        std::vector<int> fds;
        for (int i = 0; i < 25; ++i) fds.push_back(connectNonBlocking(port));
        std::this_thread::sleep_for(milliseconds(50));
        for (std::size_t i = 0; i < fds.size(); ++i) {
          pollfd p{fds[i], POLLOUT, 0};
          if (::poll(&p, 1, 0) == 1 && (p.revents & POLLOUT) != 0) ++established;
          if (i % 2 == 1) [[maybe_unused]]
            auto sent = ::send(fds[i], "\0\1\0", 3, MSG_NOSIGNAL);
          closeRaw(fds[i], i % 2 == 0);
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  return established;
}

class Attack : public ::testing::Test {
 protected:
  void SetUp() override {
    // The shipped sim cell with small limits: 4 slots, frame 300 ms, idle 3 s, evict after 0.5 s.
    config_file = copyShippedSimCell(dir.path(), port, "max_clients: 8",
                                     "max_clients: " + std::to_string(kMaxClients) +
                                         "\n  idle_timeout_ms: 3000\n  frame_timeout_ms: " +
                                         std::to_string(kFrameTimeout.count()) +
                                         "\n  evict_idle_after_ms: 500");
    const service::DaemonConfig config = service::loadDaemonConfig(config_file);
    ASSERT_EQ(config.modbus.max_clients, kMaxClients);
    ASSERT_EQ(config.modbus.frame_timeout_ms, kFrameTimeout.count());
    daemon = std::make_unique<Process>(daemonArgs(config_file), dir / "daemon.log");
    Plc probe(port);
    ASSERT_TRUE(probe.connect(kStart)) << daemon->log();
    ASSERT_TRUE(probe.waitForState(cell::CellState::kReady, kStart)) << daemon->log();
    plc = std::make_unique<PollingPlc>(port, service::simulatedSetpoints(config, 1));
    plc->start();
  }

  // The PLC drops its connection, waits 400 ms (others may take the slot meanwhile), reconnects.
  void expectGetsIn(const char* phase, int times) {
    for (int i = 0; i < times; ++i) {
      const double ms = plc->reconnect(milliseconds(400));
      std::printf("attack: %s: PLC back in %.1f ms after its first connect attempt\n", phase, ms);
      EXPECT_LT(ms, static_cast<double>(kGetInWithin.count())) << phase << "\n" << daemon->log();
    }
  }

  // eventCount() once it is above 0, or 0 after 11 s (a summary comes within one 10 s window).
  int countWithin11s(const std::string& line_text, const std::string& kind) {
    const auto end = Clock::now() + milliseconds(11000);
    int n = eventCount(daemon->log(), line_text, kind);
    while (n == 0 && Clock::now() < end) {
      std::this_thread::sleep_for(milliseconds(100));
      n = eventCount(daemon->log(), line_text, kind);
    }
    return n;
  }

  // (a) Idle connections hold every other slot and take back any slot that is freed.
  void idleClientsHoldTheSlots() {
    const SlotHolders idle(port, kMaxClients + 2, std::nullopt);
    std::this_thread::sleep_for(milliseconds(1200));
    expectGetsIn("idle slot holders", 2);
    const int evicted = countWithin11s("no request for the longest time, slot given", "evicted");
    std::printf("attack: idle: %d connections opened, %d idle ones evicted for newcomers\n",
                idle.connects(), evicted);
    EXPECT_GT(evicted, 0) << daemon->log();
  }

  // (b) Clients trickle a frame, one byte every 100 ms: it never completes within 300 ms.
  void tricklingClientsHoldTheSlots() {
    const SlotHolders trickle(port, kMaxClients + 2, milliseconds(100));
    std::this_thread::sleep_for(milliseconds(1200));
    expectGetsIn("trickling slot holders", 2);
    EXPECT_EQ(trickle.framesCompleted(), 0) << "a trickled frame outlived frame_timeout";
    EXPECT_GT(countWithin11s("request not completed within frame_timeout", "closed frame_timeout"), 0)
        << daemon->log();
    std::printf(
        "attack: trickle: a partial frame was closed %.0f ms after its first byte at most\n",
        trickle.longestFrameMs());
    EXPECT_LT(trickle.longestFrameMs(), static_cast<double>(kFrameTimeout.count() + 400));
  }

  // (c) 2000 connects; the PLC keeps its connection, and reconnects twice in the middle of it.
  void connectStorm() {
    const int lost_before = plc->report().lost_connections;
    std::thread reconnect_midway([this] {
      std::this_thread::sleep_for(milliseconds(200));
      expectGetsIn("connect storm", 2);
    });
    const auto t0 = Clock::now();
    const int established = storm(port, 2000);
    const double storm_ms = msSince(t0);
    reconnect_midway.join();
    std::printf("attack: storm: 2000 connects (%d established) in %.0f ms\n", established,
                storm_ms);
    EXPECT_EQ(plc->report().lost_connections, lost_before) << "the storm pushed the PLC out";
  }

  // (d) SIGTERM while a pick runs, with idle clients in the other slots: the PLC reads the
  // result of that pick before the server closes, and the daemon exits 0.
  void sigtermDuringACycle() {
    const SlotHolders idle(port, kMaxClients, std::nullopt);
    plc->setRequestsLeft(0);
    const auto deadline = Clock::now() + milliseconds(10000);
    while (plc->report().in_flight != 0 && Clock::now() < deadline) {
      std::this_thread::sleep_for(kPoll);
    }
    plc->setWatchState(true);
    plc->setReconnect(false);
    plc->setRequestsLeft(1);
    while (!plc->report().saw_busy && Clock::now() < deadline) std::this_thread::sleep_for(kPoll);
    const PollingPlc::Report before = plc->report();
    ASSERT_TRUE(before.saw_busy) << "no cycle was seen busy\n" << daemon->log();
    ASSERT_NE(before.in_flight, 0);
    const auto term_at = Clock::now();
    daemon->signal(SIGTERM);
    EXPECT_EQ(daemon->wait(milliseconds(10000)), 0) << daemon->log();
    const PollingPlc::Report r = plc->report();
    ASSERT_TRUE(r.closed_at) << "the server never closed the PLC's connection";
    std::printf("attack: SIGTERM: the server closed the PLC's connection after %.0f ms\n",
                std::chrono::duration<double, std::milli>(*r.closed_at - term_at).count());
    EXPECT_EQ(r.last_answered, before.in_flight) << "the in-flight result was never read\n"
                                                 << daemon->log();
    EXPECT_EQ(daemon->log().find("last result unread"), std::string::npos) << daemon->log();
  }

  ScratchDir dir;
  const int port = freePort();
  fs::path config_file;
  std::unique_ptr<Process> daemon;
  std::unique_ptr<PollingPlc> plc;
};

TEST_F(Attack, PlcGetsInAndReadsOnlyTrueResultsWhateverOtherClientsDo) {
  ASSERT_TRUE(plc);
  idleClientsHoldTheSlots();
  tricklingClientsHoldTheSlots();
  connectStorm();
  sigtermDuringACycle();
  const PollingPlc::Report r = plc->report();
  std::printf("attack: PLC: %zu reads, p50 %.2f ms, p99 %.2f ms, max %.2f ms; %d results\n",
              r.read_ms.size(), percentile(r.read_ms, 0.5), percentile(r.read_ms, 0.99),
              percentile(r.read_ms, 1.0), r.results);
  for (const auto& v : r.violations) ADD_FAILURE() << v;
  EXPECT_EQ(r.lost_connections, 1) << "the PLC lost its connection other than at the stop";
  EXPECT_GT(r.results, 5);
}

}  // namespace
}  // namespace pickcell::integration
