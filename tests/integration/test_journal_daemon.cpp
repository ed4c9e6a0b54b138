// The real pickcelld writing to the journal, as under systemd: its stderr is the stream that
// JOURNAL_STREAM names, and /run/systemd/journal/socket is, in the daemon's private mount
// namespace, a bind mount of a datagram socket this test reads. Picks by a real Modbus client
// arrive as journal entries with their PICKCELL_* fields and priorities; nothing of them goes to
// the stream. Skipped only where a private mount namespace is not allowed (not root).
#include <gtest/gtest.h>

#include <sched.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/un.h>

#include <atomic>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>

#include "daemon_harness.hpp"

namespace pickcell::integration {
namespace {

constexpr auto kStart = milliseconds(20000);
constexpr auto kCycle = milliseconds(10000);
constexpr int kNoNamespace = 77;

using Entry = std::map<std::string, std::string>;

// One native-protocol datagram: "KEY=value\n" fields, or "KEY\n" + 64-bit LE size + value + "\n".
Entry parseEntry(const std::string& data) {
  Entry fields;
  std::size_t at = 0;
  while (at < data.size()) {
    const std::size_t nl = data.find('\n', at);
    if (nl == std::string::npos) break;
    const std::size_t eq = data.find('=', at);
    if (eq != std::string::npos && eq < nl) {
      fields[data.substr(at, eq - at)] = data.substr(eq + 1, nl - eq - 1);
      at = nl + 1;
      continue;
    }
    std::uint64_t size = 0;
    if (nl + 1 + sizeof(size) > data.size()) break;
    std::memcpy(&size, data.data() + nl + 1, sizeof(size));
    fields[data.substr(at, nl - at)] = data.substr(nl + 1 + sizeof(size), size);
    at = nl + 1 + sizeof(size) + size + 1;
  }
  return fields;
}

// The journal's side: a datagram socket at `path`, drained by a thread (the kernel queues only
// a few datagrams per socket).
class FakeJournal {
 public:
  explicit FakeJournal(const fs::path& path)
      : fd_(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
    thread_ = std::thread([this] { drain(); });
  }
  ~FakeJournal() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
  }
  bool bound() const { return bound_; }
  std::vector<Entry> entries() {
    const std::lock_guard lock(mutex_);
    return entries_;
  }

 private:
  void drain() {
    std::vector<char> buf(1 << 16);
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
      if (n <= 0) continue;
      const std::lock_guard lock(mutex_);
      entries_.push_back(parseEntry(std::string(buf.data(), static_cast<std::size_t>(n))));
    }
  }

  int fd_;
  bool bound_ = false;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<Entry> entries_;
  std::thread thread_;
};

// pickcelld in a private mount namespace where /run/systemd/journal/socket is `socket`; stdout
// and stderr go to `log`, which JOURNAL_STREAM names. Exit code kNoNamespace: not allowed here.
pid_t startJournaledDaemon(const fs::path& config, const fs::path& socket, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  ::dup2(fd, STDOUT_FILENO);
  ::dup2(fd, STDERR_FILENO);
  // Private first, so that nothing mounted here reaches the host's /run.
  if (::unshare(CLONE_NEWNS) != 0 || ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) ||
      ::mount("tmpfs", "/run", "tmpfs", 0, "mode=0755") != 0) {
    ::_exit(kNoNamespace);
  }
  ::mkdir("/run/systemd", 0755);
  ::mkdir("/run/systemd/journal", 0755);
  ::close(::open("/run/systemd/journal/socket", O_WRONLY | O_CREAT, 0600));
  if (::mount(socket.c_str(), "/run/systemd/journal/socket", nullptr, MS_BIND, nullptr) != 0) {
    ::_exit(kNoNamespace);
  }
  struct stat st {};
  ::fstat(STDERR_FILENO, &st);
  const std::string stream = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  ::setenv("JOURNAL_STREAM", stream.c_str(), 1);
  std::vector<std::string> argv = daemonArgs(config);
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  ::execv(args[0], args.data());
  ::_exit(127);
}

std::optional<Entry> findEntry(FakeJournal& journal, const std::string& key,
                               const std::string& value) {
  const auto deadline = Clock::now() + kCycle;
  while (Clock::now() < deadline) {
    for (const Entry& e : journal.entries()) {
      const auto it = e.find(key);
      if (it != e.end() && it->second == value) return e;
    }
    std::this_thread::sleep_for(milliseconds(20));
  }
  return std::nullopt;
}

TEST(JournalDaemon, PicksArriveAsJournalEntriesWithTheirFields) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config = copyShippedSimCell(dir.path(), port);
  FakeJournal journal(dir / "journal.socket");
  ASSERT_TRUE(journal.bound());
  const pid_t pid = startJournaledDaemon(config, dir / "journal.socket", dir / "daemon.log");
  Plc plc(port);
  if (!plc.connect(kStart)) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid && WIFEXITED(status) &&
        WEXITSTATUS(status) == kNoNamespace) {
      GTEST_SKIP() << "a private mount namespace is not allowed here (needs root)";
    }
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    FAIL() << readText(dir / "daemon.log");
  }
  ASSERT_TRUE(plc.waitForState(cell::CellState::kReady, kStart)) << readText(dir / "daemon.log");
  const std::uint16_t good = plc.sendRequest(1, 1);
  ASSERT_TRUE(plc.waitForResult(good, kCycle));
  const std::uint16_t bad = plc.sendRequest(1, 99);
  ASSERT_TRUE(plc.waitForResult(bad, kCycle));

  const auto success = findEntry(journal, "PICKCELL_REQUEST_ID", std::to_string(good));
  ASSERT_TRUE(success) << journal.entries().size() << " entries";
  EXPECT_EQ(success->at("PICKCELL_RESULT"), "success");
  EXPECT_EQ(success->at("PICKCELL_JOB"), "1");
  EXPECT_EQ(success->at("PICKCELL_COMMAND"), "locate_and_pick");
  EXPECT_GT(std::stoi(success->at("PICKCELL_CYCLE_MS")), 0);
  EXPECT_EQ(success->at("PRIORITY"), "6");
  EXPECT_EQ(success->at("SYSLOG_IDENTIFIER"), "pickcelld");
  EXPECT_EQ(success->at("MESSAGE").rfind("request " + std::to_string(good), 0), 0u)
      << success->at("MESSAGE");
  const auto failure = findEntry(journal, "PICKCELL_RESULT", "unknown_job");
  ASSERT_TRUE(failure);
  EXPECT_EQ(failure->at("PICKCELL_JOB"), "99");
  EXPECT_EQ(failure->at("PRIORITY"), "4");
  // The other lines went to the journal too, with their priorities.
  EXPECT_TRUE(findEntry(journal, "PRIORITY", "5"));  // notice: ready, calibration

  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_TRUE(findEntry(journal, "MESSAGE", "pickcelld stopped"));
  // Nothing of it on the stream: the journal had every line.
  EXPECT_EQ(readText(dir / "daemon.log").find("request " + std::to_string(good)), std::string::npos)
      << readText(dir / "daemon.log");
}

}  // namespace
}  // namespace pickcell::integration
