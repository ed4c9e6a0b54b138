// Test harness for the integration tests: the real pickcelld process (fork/exec, its stderr in a
// file), a scratch directory with a configuration on a free port, and a libmodbus client that
// plays the PLC's side of the handshake.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "cell/register_map.hpp"
#include "cell/word_codec.hpp"
#include "geometry/pose_convention.hpp"
#include "support/free_port.hpp"

namespace pickcell::integration {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

inline std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void writeText(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

class ScratchDir {
 public:
  ScratchDir() {
    std::string pattern = (fs::temp_directory_path() / "pickcell-it-XXXXXX").string();
    path_ = ::mkdtemp(pattern.data());
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

using testing::freePort;

/// The shipped simulated cell (config/pickcelld.yaml and its files) copied into `dir`, listening
/// on `port`, with its state directory `dir/state`. Returns the configuration's path.
inline fs::path copyShippedSimCell(const fs::path& dir, int port,
                                   const std::string& extra_edits_from = "",
                                   const std::string& extra_edits_to = "") {
  const fs::path source = fs::path(PICKCELL_SOURCE_DIR) / "config";
  for (const char* name : {"sim-calibration.yaml", "work-target.yaml", "flange-board.yaml"}) {
    fs::copy_file(source / name, dir / name, fs::copy_options::overwrite_existing);
  }
  std::string text = readText(source / "pickcelld.yaml");
  text = std::regex_replace(text, std::regex("port: 1502"), "port: " + std::to_string(port));
  // No status page unless a test asks: parallel daemons would all want port 8080.
  text = std::regex_replace(text, std::regex("port: 8080"), "port: 0");
  text = std::regex_replace(text, std::regex("state_directory: .*"), "state_directory: state");
  if (!extra_edits_from.empty()) {
    text = std::regex_replace(text, std::regex(extra_edits_from), extra_edits_to);
  }
  writeText(dir / "pickcelld.yaml", text);
  return dir / "pickcelld.yaml";
}

/// pickcelld (or another program) as a child process.
class Process {
 public:
  /// Starts `argv[0]` with the extra environment `env` ("NAME=value"); stdout and stderr go to
  /// `log_file`.
  Process(std::vector<std::string> argv, const fs::path& log_file,
          const std::vector<std::string>& env = {})
      : log_file_(log_file) {
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
      for (const auto& e : env) ::putenv(const_cast<char*>(e.c_str()));
      ::execv(args[0], args.data());
      ::_exit(127);
    }
  }
  ~Process() {
    if (pid_ > 0 && !exit_code_) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  void signal(int number) const { ::kill(pid_, number); }
  std::string log() const { return readText(log_file_); }

  /// Exit code (128 + signal if killed), or nullopt if it is still running after `timeout`.
  std::optional<int> wait(milliseconds timeout) {
    if (exit_code_) return exit_code_;
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return exit_code_;
      }
      if (Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(milliseconds(10));
    }
  }
  bool running() { return !wait(milliseconds(0)).has_value(); }

 private:
  fs::path log_file_;
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
};

/// Waits until the daemon's log holds `text`; false after `timeout`.
inline bool waitForLog(const Process& daemon, const std::string& text, milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (daemon.log().find(text) == std::string::npos) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(milliseconds(20));
  }
  return true;
}

inline std::vector<std::string> daemonArgs(const fs::path& config) {
  return {PICKCELLD_BINARY, "--config", config.string()};
}

/// The PLC side, over libmodbus.
class Plc {
 public:
  explicit Plc(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 2, 0);
  }
  ~Plc() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Plc(const Plc&) = delete;
  Plc& operator=(const Plc&) = delete;

  bool connect() { return modbus_connect(ctx_) == 0; }
  /// Connects, retrying until `timeout` (the service may still be starting).
  bool connect(milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (!connect()) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(milliseconds(50));
    }
    return true;
  }

  /// Reads registers; nullopt with `last_errno` set on failure (exception or I/O).
  std::optional<std::vector<std::uint16_t>> read(int address, int count) {
    std::vector<std::uint16_t> words(static_cast<std::size_t>(count));
    if (modbus_read_registers(ctx_, address, count, words.data()) != count) {
      last_errno = errno;
      return std::nullopt;
    }
    return words;
  }
  std::uint16_t reg(int address) {
    const auto w = read(address, 1);
    return w ? (*w)[0] : 0xDEAD;
  }
  bool write(int address, const std::vector<std::uint16_t>& words) {
    const int n = static_cast<int>(words.size());
    if (modbus_write_registers(ctx_, address, n, words.data()) != n) {
      last_errno = errno;
      return false;
    }
    return true;
  }
  bool writeSingle(int address, std::uint16_t value) {
    if (modbus_write_register(ctx_, address, value) != 1) {
      last_errno = errno;
      return false;
    }
    return true;
  }

  cell::CellState state() { return static_cast<cell::CellState>(reg(cell::reg::kState)); }

  bool waitForState(cell::CellState wanted, milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (state() != wanted) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(milliseconds(5));
    }
    return true;
  }

  /// Writes command, job, a robot pose and a new request_id in one FC16; returns the id.
  std::uint16_t sendRequest(std::uint16_t command, std::uint16_t job) {
    const std::uint16_t id = static_cast<std::uint16_t>(reg(cell::reg::kRequestId) + 1);
    std::vector<std::uint16_t> words = {command, job};
    const std::vector<double> home = {400, 0, 500, 180, 0, 0};
    for (double v : home) {
      const cell::Words w = cell::encodeFloat32(static_cast<float>(v), cell::WordOrder::kAbcd);
      words.insert(words.end(), w.begin(), w.end());
    }
    words.push_back(id);
    if (!write(cell::reg::kCommand, words)) return 0;
    return id;
  }

  struct Result {
    std::uint16_t response_id = 0;
    cell::ResultCode code = cell::ResultCode::kPending;
    std::uint16_t command = 0;
    std::uint16_t job = 0;
    std::vector<double> setpoint;  ///< xyz_mm_rpy_deg (float32 ABCD, the test configs' format)
    std::uint16_t cycle_time_ms = 0;
    double rms_px = 0;
  };

  /// Polls the result block until response_id == `id`.
  std::optional<Result> waitForResult(std::uint16_t id, milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      const auto block =
          read(cell::reg::kResultBase, cell::reg::kResultEnd - cell::reg::kResultBase);
      if (block && (*block)[0] == id) return decode(*block);
      if (Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(milliseconds(2));
    }
  }

  static Result decode(const std::vector<std::uint16_t>& b) {
    Result r;
    r.response_id = b[0];
    r.code = static_cast<cell::ResultCode>(b[1]);
    r.command = b[2];
    r.job = b[3];
    for (int i = 0; i < 6; ++i) {
      const std::size_t at = static_cast<std::size_t>(4 + 2 * i);
      r.setpoint.push_back(cell::decodeFloat32({b[at], b[at + 1]}, cell::WordOrder::kAbcd));
    }
    r.cycle_time_ms = b[16];
    r.rms_px = cell::decodeFloat32({b[17], b[18]}, cell::WordOrder::kAbcd);
    return r;
  }

  int last_errno = 0;

 private:
  modbus_t* ctx_;
};

/// Distance of a setpoint (xyz_mm_rpy_deg values) to the nearest truth: {mm, deg, index}.
struct Match {
  double mm = 1e9;
  double deg = 1e9;
  std::size_t index = 0;
};
inline Match nearestTruth(const std::vector<double>& setpoint,
                          const std::vector<geometry::Transform>& truth) {
  const geometry::Transform pose =
      geometry::fromValues(geometry::PoseConvention::kXyzMmRpyDeg, setpoint);
  Match best;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const double mm = geometry::translationDistance(truth[i], pose);
    if (mm < best.mm) best = {mm, geometry::rotationAngleDeg(truth[i], pose), i};
  }
  return best;
}

}  // namespace pickcell::integration

// ---------------------------------------------------------------------------------------------
// A child process spoken to line by line over pipes (test_commissioning.cpp drives the pymodbus
// PLC this way), and the `key=value ...` lines it answers with.
#include <poll.h>

#include <csignal>
#include <map>

namespace pickcell::integration {

class PipedProcess {
 public:
  /// Starts `argv[0]` with its stdin and stdout on pipes to this process and its stderr in
  /// `stderr_file`. The pipes are close-on-exec here, so other children never hold them open.
  PipedProcess(std::vector<std::string> argv, const fs::path& stderr_file)
      : stderr_file_(stderr_file) {
    std::signal(SIGPIPE, SIG_IGN);  // a write to a child that died must fail, not kill the test
    int to_child[2] = {-1, -1};
    int from_child[2] = {-1, -1};
    if (::pipe2(to_child, O_CLOEXEC) != 0 || ::pipe2(from_child, O_CLOEXEC) != 0) return;
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      ::dup2(to_child[0], STDIN_FILENO);
      ::dup2(from_child[1], STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    ::close(to_child[0]);
    ::close(from_child[1]);
    in_ = to_child[1];
    out_ = from_child[0];
  }
  ~PipedProcess() {
    if (in_ >= 0) ::close(in_);
    if (pid_ > 0 && !exit_code_ && !wait(milliseconds(3000))) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    if (out_ >= 0) ::close(out_);
  }
  PipedProcess(const PipedProcess&) = delete;
  PipedProcess& operator=(const PipedProcess&) = delete;

  pid_t pid() const { return pid_; }
  std::string stderrText() const { return readText(stderr_file_); }

  bool writeLine(const std::string& line) {
    const std::string text = line + "\n";
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(in_, text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return false;
      done += static_cast<std::size_t>(n);
    }
    return true;
  }

  /// The next line the child writes (without the newline); nullopt on timeout or end of file.
  std::optional<std::string> readLine(milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      const std::size_t newline = buffer_.find('\n');
      if (newline != std::string::npos) {
        std::string line = buffer_.substr(0, newline);
        buffer_.erase(0, newline + 1);
        return line;
      }
      const auto left =
          std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return std::nullopt;
      pollfd p{out_, POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(left));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return std::nullopt;
      char chunk[4096];
      const ssize_t n = ::read(out_, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  /// Exit code (128 + signal if killed), or nullopt if it is still running after `timeout`.
  std::optional<int> wait(milliseconds timeout) {
    if (exit_code_) return exit_code_;
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return exit_code_;
      }
      if (r < 0 || Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(milliseconds(10));
    }
  }

 private:
  fs::path stderr_file_;
  pid_t pid_ = -1;
  int in_ = -1;
  int out_ = -1;
  std::string buffer_;
  std::optional<int> exit_code_;
};

/// A `key=value key=value ...` line split into its fields.
inline std::map<std::string, std::string> parseFields(const std::string& line) {
  std::map<std::string, std::string> fields;
  std::istringstream words(line);
  std::string word;
  while (words >> word) {
    const std::size_t eq = word.find('=');
    if (eq == std::string::npos) {
      fields[word] = "";
    } else {
      fields[word.substr(0, eq)] = word.substr(eq + 1);
    }
  }
  return fields;
}

/// Every regular file under `root` (relative path -> bytes), to show that nothing changed.
inline std::map<std::string, std::string> snapshotFiles(const fs::path& root) {
  std::map<std::string, std::string> files;
  std::error_code ec;
  if (!fs::exists(root, ec)) return files;
  // records/ is the cycle log, written by its own thread for every answer: not state.
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator();
       ++it) {
    if (it.depth() == 0 && it->path().filename() == "records") {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file()) {
      files[fs::relative(it->path(), root).string()] = readText(it->path());
    }
  }
  return files;
}

}  // namespace pickcell::integration
