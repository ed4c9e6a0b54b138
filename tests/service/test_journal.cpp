// pickcelld's log outputs on real file descriptors, each in a child process whose stderr is the
// pipe or socket under test:
// - text: a real pipe as stderr gets "<UTC time> <level> <message>" lines, no "<N>" prefix;
// - JOURNAL_STREAM detection against fstat of the real descriptor;
// - the journal: in a private mount namespace the child binds its own AF_UNIX datagram socket at
//   /run/systemd/journal/socket (a tmpfs over /run, invisible outside), logs through
//   sd_journal_sendv, and hands every datagram back; the test parses the native protocol and
//   checks the fields, the binary-safe form of a multi-line message, and the "<N>" fallback to
//   the stream when the socket refuses.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iostream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cell/pick_cycle.hpp"
#include "cell/register_map.hpp"
#include "service/journal.hpp"
#include "service/logging.hpp"

namespace pickcell::service {
namespace {

constexpr int kSkipExit = 77;

// "DEV:INODE" of a descriptor or a path, as systemd writes JOURNAL_STREAM; "" if it fails.
std::string devIno(const struct stat& st) {
  return std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
}

std::string devIno(int fd) {
  struct stat st {};
  return ::fstat(fd, &st) == 0 ? devIno(st) : "";
}

std::string devIno(const char* path) {
  struct stat st {};
  return ::stat(path, &st) == 0 ? devIno(st) : "";
}

// The child's report: tagged, length-prefixed chunks ('D' datagram, 'S' stream bytes, 'E' error,
// 'K' reason to skip) on a pipe.
void sendChunk(int fd, char tag, const std::string& bytes) {
  const std::uint64_t size = bytes.size();
  std::string frame(1, tag);
  frame.append(reinterpret_cast<const char*>(&size), sizeof(size));
  frame += bytes;
  std::size_t done = 0;
  while (done < frame.size()) {
    const ssize_t n = ::write(fd, frame.data() + done, frame.size() - done);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

struct Chunk {
  char tag;
  std::string bytes;
};

std::vector<Chunk> parseChunks(const std::string& report) {
  std::vector<Chunk> chunks;
  std::size_t at = 0;
  while (at + 1 + sizeof(std::uint64_t) <= report.size()) {
    std::uint64_t size = 0;
    std::memcpy(&size, report.data() + at + 1, sizeof(size));
    const std::size_t start = at + 1 + sizeof(size);
    if (start + size > report.size()) break;
    chunks.push_back({report[at], report.substr(start, size)});
    at = start + size;
  }
  return chunks;
}

struct ChildResult {
  int exit_code = -1;
  std::string output;  ///< everything the child wrote to `out`
};

// Runs `body(out)` in a forked child (its own process: fd 2 and the mount table are its own) and
// collects what it writes to `out`. The child never returns into the test framework.
ChildResult runChild(const std::function<int(int out)>& body) {
  int pipe_fds[2];
  EXPECT_EQ(::pipe2(pipe_fds, O_CLOEXEC), 0);
  std::cout.flush();
  std::cerr.flush();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(pipe_fds[0]);
    const int code = body(pipe_fds[1]);
    std::cerr.flush();
    ::_exit(code);
  }
  ::close(pipe_fds[1]);
  ChildResult result;
  char buf[4096];
  ssize_t n = 0;
  while ((n = ::read(pipe_fds[0], buf, sizeof(buf))) > 0) result.output.append(buf, n);
  ::close(pipe_fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

// One native-protocol entry: "KEY=value\n", or "KEY\n" + 64-bit LE size + value + "\n" for a
// value that holds a newline. Sets `binary` to the keys sent in the second form.
std::map<std::string, std::string> parseEntry(const std::string& data,
                                              std::vector<std::string>* binary = nullptr) {
  std::map<std::string, std::string> fields;
  std::size_t at = 0;
  while (at < data.size()) {
    const std::size_t nl = data.find('\n', at);
    const std::size_t eq = data.find('=', at);
    if (nl == std::string::npos) {
      ADD_FAILURE() << "field without a newline at byte " << at;
      break;
    }
    if (eq != std::string::npos && eq < nl) {
      fields[data.substr(at, eq - at)] = data.substr(eq + 1, nl - eq - 1);
      at = nl + 1;
      continue;
    }
    const std::string key = data.substr(at, nl - at);
    std::uint64_t size = 0;  // little-endian on the wire; this test runs on x86-64/arm64 LE
    if (nl + 1 + sizeof(size) > data.size()) {
      ADD_FAILURE() << "binary field " << key << " truncated";
      break;
    }
    std::memcpy(&size, data.data() + nl + 1, sizeof(size));
    const std::size_t value_at = nl + 1 + sizeof(size);
    EXPECT_LE(value_at + size + 1, data.size()) << key;
    EXPECT_EQ(data[value_at + size], '\n') << key;
    fields[key] = data.substr(value_at, size);
    if (binary != nullptr) binary->push_back(key);
    at = value_at + size + 1;
  }
  return fields;
}

TEST(JournalStream, MatchesOnlyTheDeviceAndInodeOfTheDescriptor) {
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  struct stat st {};
  ASSERT_EQ(::fstat(fds[1], &st), 0);
  const std::string dev = std::to_string(st.st_dev);
  const std::string ino = std::to_string(st.st_ino);
  EXPECT_TRUE(journalStreamMatches(fds[1], (dev + ":" + ino).c_str()));
  EXPECT_TRUE(journalStreamMatches(fds[0], (dev + ":" + ino).c_str()));  // the same pipe
  EXPECT_FALSE(journalStreamMatches(fds[1], (dev + ":" + std::to_string(st.st_ino + 1)).c_str()));
  EXPECT_FALSE(journalStreamMatches(fds[1], (std::to_string(st.st_dev + 1) + ":" + ino).c_str()));
  for (const char* bad : {"", ":", "1", "1:", ":2", "x:2", "1:2x", " 1:2", "1:2:3", "-1:2"}) {
    EXPECT_FALSE(journalStreamMatches(fds[1], bad)) << "'" << bad << "'";
  }
  EXPECT_FALSE(journalStreamMatches(fds[1], nullptr));
  ::close(fds[0]);
  ::close(fds[1]);
  // A closed descriptor matches nothing, not even its old numbers.
  EXPECT_FALSE(journalStreamMatches(fds[1], (dev + ":" + ino).c_str()));
}

TEST(LoggerText, APipeAsStderrGetsUtcTimestampsAndLevelNamesWithoutPriorityPrefix) {
  const auto before = std::chrono::system_clock::now();
  const ChildResult child = runChild([](int out) {
    ::dup2(out, 2);
    // Inherited from a journal-connected parent but redirected: must not count as the journal.
    ::setenv("JOURNAL_STREAM", devIno("/").c_str(), 1);
    Logger log(std::cerr, LogLevel::kInfo, stderrLogOutput());
    log.warning("status: fault: camera_fault");
    log.info("first line\nsecond line");
    log.debug("below the level");
    log.cycle(CycleLogFields{7, "locate_and_pick", 2, "target_not_found", 412}, LogLevel::kWarning,
              "request 7 locate_and_pick job 2: target_not_found");
    return log.output() == LogOutput::kText ? 0 : 3;
  });
  const auto after = std::chrono::system_clock::now();
  ASSERT_EQ(child.exit_code, 0) << "the pipe was taken for the journal";
  std::istringstream lines(child.output);
  std::vector<std::string> got;
  for (std::string line; std::getline(lines, line);) got.push_back(line);
  ASSERT_EQ(got.size(), 4u) << child.output;
  const std::regex format(R"((\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z) (warning|info) (.*))");
  const std::vector<std::string> expected{"status: fault: camera_fault", "first line",
                                          "second line",
                                          "request 7 locate_and_pick job 2: target_not_found"};
  for (std::size_t i = 0; i < got.size(); ++i) {
    std::smatch m;
    ASSERT_TRUE(std::regex_match(got[i], m, format)) << got[i];
    EXPECT_EQ(m[3].str(), expected[i]);
    EXPECT_EQ(got[i].find('<'), std::string::npos) << got[i];
    // The stamp is UTC and now: between the clock readings around the child (whole ms).
    EXPECT_GE(m[1].str(), utcTimestamp(before - std::chrono::milliseconds(1))) << got[i];
    EXPECT_LE(m[1].str(), utcTimestamp(after + std::chrono::milliseconds(1))) << got[i];
  }
  EXPECT_EQ(got[0].substr(24, 9), " warning ");
  EXPECT_EQ(got[1].substr(24, 6), " info ");
}

TEST(LoggerText, TimestampIsIsoUtcWithMilliseconds) {
  using namespace std::chrono;
  // 2024-02-29 23:59:58.007 UTC: a leap day, and a millisecond part with leading zeros.
  const system_clock::time_point t{seconds(1709251198) + milliseconds(7)};
  EXPECT_EQ(utcTimestamp(t), "2024-02-29T23:59:58.007Z");
}

TEST(LoggerFields, CycleFieldsComeFromTheOutcome) {
  cell::CycleOutcome outcome;
  outcome.result.response_id = 4242;
  outcome.result.command = static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
  outcome.result.job = 3;
  outcome.result.code = cell::ResultCode::kTargetNotFound;
  outcome.result.cycle_time_ms = 187;
  const CycleLogFields f = cycleLogFields(outcome);
  EXPECT_EQ(f.request_id, 4242u);
  EXPECT_EQ(f.command, "locate_and_pick");
  EXPECT_EQ(f.job, 3u);
  EXPECT_EQ(f.result, "target_not_found");
  EXPECT_EQ(f.cycle_ms, 187u);
  outcome.result.command = 999;  // unknown: the number, as the log line says it
  EXPECT_EQ(cycleLogFields(outcome).command, "999");
}

// The child of the journal test: a private /run with a journal socket of its own, fd 2 a stream
// socket that JOURNAL_STREAM names (as systemd sets it up), then the logger as pickcelld makes it.
int journalChild(int out) {
  if (::unshare(CLONE_NEWNS) != 0) {
    sendChunk(out, 'K', std::string("unshare(CLONE_NEWNS): ") + std::strerror(errno));
    return kSkipExit;
  }
  // Private first, so the tmpfs below never propagates to the host's /run.
  if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
      ::mount("tmpfs", "/run", "tmpfs", 0, "mode=0755") != 0) {
    sendChunk(out, 'K', std::string("mount tmpfs on /run: ") + std::strerror(errno));
    return kSkipExit;
  }
  ::mkdir("/run/systemd", 0755);
  ::mkdir("/run/systemd/journal", 0755);
  const int journal = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, "/run/systemd/journal/socket");
  if (::bind(journal, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    sendChunk(out, 'E', std::string("bind journal socket: ") + std::strerror(errno));
    return 1;
  }
  int stream[2];
  ::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, stream);
  ::dup2(stream[0], 2);
  ::setenv("JOURNAL_STREAM", devIno(2).c_str(), 1);

  Logger log(std::cerr, LogLevel::kInfo, stderrLogOutput());
  if (log.output() != LogOutput::kJournal) {
    sendChunk(out, 'E', "stderrLogOutput() did not see the journal stream");
    return 1;
  }
  log.cycle(CycleLogFields{7, "locate_and_pick", 2, "target_not_found", 412}, LogLevel::kWarning,
            "request 7 locate_and_pick job 2: target_not_found (no board) cycle 412 ms");
  log.info("first line\nsecond line\n");
  log.debug("below the level: not sent");
  log.notice("pickcelld ready, Modbus port 1502");
  // Fewer datagrams than the socket queue holds (net.unix.max_dgram_qlen, 10 by default).
  char buf[65536];
  ssize_t n = 0;
  while ((n = ::recv(journal, buf, sizeof(buf), MSG_DONTWAIT)) >= 0) {
    sendChunk(out, 'D', std::string(buf, static_cast<std::size_t>(n)));
  }
  // journald gone but its socket file left: the line goes to the stream, prefixed.
  ::close(journal);
  log.warning("journal gone");
  std::cerr.flush();
  std::string streamed;
  while ((n = ::recv(stream[1], buf, sizeof(buf), MSG_DONTWAIT)) > 0) streamed.append(buf, n);
  sendChunk(out, 'S', streamed);
  sendChunk(out, 'F', std::to_string(log.journalFailures()));
  return 0;
}

TEST(LoggerJournal, CycleLinesArriveWithTheirFieldsOnTheJournalSocket) {
  const ChildResult child = runChild(journalChild);
  std::vector<Chunk> chunks = parseChunks(child.output);
  if (child.exit_code == kSkipExit) {
    GTEST_SKIP() << "no private mount namespace here (needs root or CAP_SYS_ADMIN): "
                 << (chunks.empty() ? std::string("?") : chunks[0].bytes);
  }
  ASSERT_EQ(child.exit_code, 0) << (chunks.empty() ? child.output : chunks.back().bytes);
  std::vector<std::string> datagrams;
  std::string streamed;
  std::string failures;
  for (const auto& c : chunks) {
    if (c.tag == 'D') datagrams.push_back(c.bytes);
    if (c.tag == 'S') streamed = c.bytes;
    if (c.tag == 'F') failures = c.bytes;
  }
  ASSERT_EQ(datagrams.size(), 3u) << "cycle, multi-line info, notice; the debug line filtered";

  std::vector<std::string> binary;
  auto cycle = parseEntry(datagrams[0], &binary);
  EXPECT_TRUE(binary.empty());
  EXPECT_EQ(cycle["MESSAGE"],
            "request 7 locate_and_pick job 2: target_not_found (no board) cycle 412 ms");
  EXPECT_EQ(cycle["PRIORITY"], "4");
  EXPECT_EQ(cycle["SYSLOG_IDENTIFIER"], "pickcelld");
  EXPECT_EQ(cycle["PICKCELL_REQUEST_ID"], "7");
  EXPECT_EQ(cycle["PICKCELL_RESULT"], "target_not_found");
  EXPECT_EQ(cycle["PICKCELL_JOB"], "2");
  EXPECT_EQ(cycle["PICKCELL_CYCLE_MS"], "412");
  EXPECT_EQ(cycle["PICKCELL_COMMAND"], "locate_and_pick");
  EXPECT_EQ(cycle.size(), 8u);  // nothing else: no CODE_FILE with the build machine's paths

  binary.clear();
  auto multi = parseEntry(datagrams[1], &binary);
  EXPECT_EQ(multi["MESSAGE"], "first line\nsecond line");  // one entry, trailing newline cut
  EXPECT_EQ(multi["PRIORITY"], "6");
  EXPECT_EQ(binary, std::vector<std::string>{"MESSAGE"});
  EXPECT_EQ(multi.count("PICKCELL_RESULT"), 0u);

  auto plain = parseEntry(datagrams[2]);
  EXPECT_EQ(plain["MESSAGE"], "pickcelld ready, Modbus port 1502");
  EXPECT_EQ(plain["PRIORITY"], "5");

  // Nothing went to the stream while the socket took the entries; then the fallback line.
  EXPECT_EQ(streamed, "<4>journal gone\n");
  EXPECT_EQ(failures, "1");
}

}  // namespace
}  // namespace pickcell::service
