// pickcell-bench-commissioning: the commissioning commands' timing on the shipped simulated cell
// (config/pickcelld.yaml, 1920x1200, the board on the simulated robot's flange). Reports:
//   1. capture_sample answer time without the grab (target: <= 100 ms), in-process: a real
//      Commissioning, PickCycle and RegisterBank fed frames rendered beforehand, split into
//      detect, PnP and the rest (PNG encode, atomic writes, next-pose suggestion);
//   2. the solve of 200 (and 60) recorded samples with 1 thread and with all cores: wall time,
//      verdict, sigma and the base_T_camera error against the scene's truth;
//   3. the real pickcelld solving those 200 samples while 4 Modbus clients poll at 100 Hz:
//      read latency idle and during the solve (target: p99 <= 5 ms), the heartbeat, the solve
//      time seen from the PLC and locate_and_pick latency meanwhile.
// A program, not a test: it prints numbers. It writes only under a new temp directory.
#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench_stats.hpp"
#include "calibration/pose_plan.hpp"
#include "cell/commissioning.hpp"
#include "cell/register_bank.hpp"
#include "cell/solve_worker.hpp"
#include "cell/state_store.hpp"
#include "cell/word_codec.hpp"
#include "service/daemon_config.hpp"
#include "support/free_port.hpp"
#include "sim/sim_scene.hpp"
#include "vision/image_io.hpp"

namespace {

namespace fs = std::filesystem;
namespace calibration = pickcell::calibration;
namespace cell = pickcell::cell;
namespace geometry = pickcell::geometry;
namespace reg = pickcell::cell::reg;
using pickcell::bench::Clock;
using pickcell::geometry::Transform;
using pickcell::service::DaemonConfig;

using pickcell::bench::ms;
using pickcell::bench::percentile;

/// "p50 x  p99 y  max z" with `unit`, `decimals` after the point.
std::string spread(const std::vector<double>& v, int decimals, const char* unit) {
  char text[160];
  std::snprintf(text, sizeof text, "p50 %7.*f %s  p99 %7.*f %s  max %7.*f %s", decimals,
                percentile(v, 50), unit, decimals, percentile(v, 99), unit, decimals,
                percentile(v, 100), unit);
  return text;
}

std::string verdictText(calibration::Verdict verdict) {
  return std::string(calibration::verdictName(verdict));
}

using pickcell::testing::freePort;

struct Options {
  int pose_samples = 60;    // section 1: the configured plan's poses (its count)
  int solve_samples = 200;  // section 2 and 3
  int idle_seconds = 5;
};

constexpr const char* kUsage =
    "usage: pickcell-bench-commissioning [--quick] [--help]\n"
    "  --quick  20 plan poses, 60 samples to solve, 2 s idle baseline (about a minute)\n"
    "Starts the pickcelld built with it; writes only under a new temp directory (then removed).\n";

std::optional<Options> parseOptions(int argc, char** argv, int* exit_code) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quick") {
      o.pose_samples = 20;
      o.solve_samples = 60;
      o.idle_seconds = 2;
    } else {
      std::fputs(kUsage, a == "--help" || a == "-h" ? stdout : stderr);
      *exit_code = a == "--help" || a == "-h" ? 0 : 2;
      return std::nullopt;
    }
  }
  return o;
}

/// Copies the shipped simulated cell's configuration and its files into `dir`, with the state
/// directory `state` (never the shipped /tmp/pickcell-sim-state) and Modbus on `port`.
fs::path writeCellConfig(const fs::path& dir, const fs::path& state, int port) {
  const fs::path source = fs::path(PICKCELL_SOURCE_DIR) / "config";
  fs::create_directories(dir);
  for (const char* name : {"sim-calibration.yaml", "work-target.yaml", "flange-board.yaml"}) {
    fs::copy_file(source / name, dir / name, fs::copy_options::overwrite_existing);
  }
  std::stringstream text;
  text << std::ifstream(source / "pickcelld.yaml").rdbuf();
  std::string config = text.str();
  config = std::regex_replace(config, std::regex("\nstate_directory: [^\n]*"),
                              "\nstate_directory: " + state.string());
  config = std::regex_replace(config, std::regex("port: 1502"), "port: " + std::to_string(port));
  config = std::regex_replace(config, std::regex("level: info"), "level: warning");
  if (config.find("state_directory: " + state.string()) == std::string::npos) {
    throw std::runtime_error("config/pickcelld.yaml has no state_directory line to replace");
  }
  const fs::path path = dir / "pickcelld.yaml";
  std::ofstream(path) << config;
  return path;
}

/// Hands out frames rendered beforehand, so a grab costs a cv::Mat header copy: what is timed
/// is the cell's own work. A wrong frame would show in the solve's error against the truth.
class PreparedFrames : public cell::FrameSource {
 public:
  PreparedFrames(std::vector<cv::Mat> images, int width, int height)
      : images_(std::move(images)), width_(width), height_(height) {}
  /// The frame the next grab returns: the one rendered for the next request's flange pose.
  void select(std::size_t index) { selected_ = index; }
  cell::Frame grab(std::chrono::milliseconds) override {
    cell::Frame frame;
    frame.status = cell::Frame::Status::kOk;
    frame.image = images_[selected_];
    frame.timestamp = Clock::now();
    return frame;
  }
  int width() const override { return width_; }
  int height() const override { return height_; }

 private:
  std::vector<cv::Mat> images_;
  int width_, height_;
  std::size_t selected_ = 0;
};

struct CaptureTimes {
  std::vector<double> answer_ms, grab_ms, detect_ms, pnp_ms, rest_ms;
  std::vector<double> png_ms;  ///< PNG encoding alone, as CaptureSet encodes, on a few frames
  std::vector<double> image_bytes;
  int failed = 0;
  double render_s = 0;  ///< rendering the frames beforehand (not part of any answer)
  fs::path capture_dir;
};

/// `count` flange poses from the configured plan, from up to 20 seeds while it finds fewer.
std::vector<Transform> plannedPoses(const DaemonConfig& config, int count) {
  calibration::PlanRequest request = *config.commissioning->plan;
  request.count = count;
  const auto wanted = static_cast<std::size_t>(count);
  std::vector<Transform> poses;
  for (const unsigned first = request.seed; poses.size() < wanted && request.seed < first + 20;
       ++request.seed) {
    for (const auto& planned : calibration::planPoses(request).poses) {
      const bool distinct = std::none_of(poses.begin(), poses.end(), [&](const Transform& p) {
        return geometry::translationDistance(p, planned.base_T_flange) < 5 &&
               geometry::rotationAngleDeg(p, planned.base_T_flange) < 2;
      });
      if (distinct && poses.size() < wanted) poses.push_back(planned.base_T_flange);
    }
  }
  return poses;
}

/// Renders the board at every pose, then records each through capture_sample (command 2) into
/// the capture set under `state_dir`, timing the answer.
CaptureTimes recordCaptures(const DaemonConfig& config, const fs::path& state_dir,
                            const std::vector<Transform>& poses) {
  CaptureTimes times;
  const auto render_start = Clock::now();
  pickcell::sim::SimScene scene(config.camera.sim);
  std::vector<cv::Mat> images;
  for (const auto& base_T_flange : poses) images.push_back(scene.nextFlange(base_T_flange).image);
  times.render_s = ms(Clock::now() - render_start) / 1000;
  for (std::size_t i = 0; i < std::min<std::size_t>(images.size(), 20); ++i) {
    const auto encode_start = Clock::now();
    [[maybe_unused]] const std::string png = pickcell::vision::encodePng(
        images[i], pickcell::vision::PngEffort::kFast);  // as CaptureSet
    times.png_ms.push_back(ms(Clock::now() - encode_start));
  }
  const auto& lens = config.camera.sim.intrinsics;
  PreparedFrames frames(std::move(images), lens.width, lens.height);
  cell::RegisterBank bank(pickcell::service::registerMapOptions(config));
  cell::PickCycle pick(pickcell::service::pickCycleConfig(config), frames);
  cell::StateStore store(state_dir);
  cell::Commissioning commissioning(config.commissioning, store, pick, frames, bank,
                                    config.calibration_source);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    cell::PlcRequest request;
    request.generation = i + 1;
    request.request_id = static_cast<std::uint16_t>(i + 1);
    request.command = static_cast<std::uint16_t>(cell::Command::kCaptureSample);
    request.base_T_flange = poses[i];  // what capture_sample uses (robot_values: the words)
    frames.select(i);
    const auto start = Clock::now();
    const cell::CycleOutcome out = commissioning.run(request);
    const double answer = ms(Clock::now() - start);
    if (out.result.code != cell::ResultCode::kSuccess) {
      ++times.failed;
      continue;
    }
    times.answer_ms.push_back(answer - out.grab_ms);
    times.grab_ms.push_back(out.grab_ms);
    times.detect_ms.push_back(out.detect_ms);
    times.pnp_ms.push_back(out.pnp_ms);
    times.rest_ms.push_back(answer - out.grab_ms - out.detect_ms - out.pnp_ms);
  }
  times.capture_dir = store.captureDirectory();
  for (const auto& entry : fs::directory_iterator(times.capture_dir / "images")) {
    times.image_bytes.push_back(static_cast<double>(entry.file_size()));
  }
  return times;
}

void printCaptures(const CaptureTimes& t, std::size_t poses) {
  std::printf("   %zu requests, %zu recorded, %d refused (frames rendered beforehand in %.1f s)\n",
              poses, t.answer_ms.size(), t.failed, t.render_s);
  const char* met = percentile(t.answer_ms, 99) <= 100 ? "met" : "NOT met";
  std::printf("   answer - grab  %s  (target <= 100 ms: %s)\n",
              spread(t.answer_ms, 1, "ms").c_str(), met);
  std::printf("     detect       %s\n", spread(t.detect_ms, 1, "ms").c_str());
  std::printf("     PnP          %s\n", spread(t.pnp_ms, 1, "ms").c_str());
  std::printf("     rest         %s  (PNG, atomic writes, suggestion)\n",
              spread(t.rest_ms, 1, "ms").c_str());
  std::printf("     PNG alone    %s  (PNG, zlib level 1, %zu frames)\n",
              spread(t.png_ms, 1, "ms").c_str(), t.png_ms.size());
  std::printf("   grab %s; image file p50 %.0f bytes, max %.0f bytes\n",
              spread(t.grab_ms, 3, "ms").c_str(), percentile(t.image_bytes, 50),
              percentile(t.image_bytes, 100));
}

struct SolveRow {
  int samples = 0, threads = 0;
  cell::SolveOutcome outcome;
  double error_mm = 0, error_deg = 0;  ///< base_T_camera against the scene's truth
  double cpu_s = 0;  ///< CPU time of this process (all threads): how many cores it really used
};

SolveRow solveOnce(const DaemonConfig& config, const fs::path& dataset, int threads,
                   const Transform& true_base_T_camera) {
  cell::SolveJob job;
  job.dataset = dataset;
  job.limits = config.commissioning->verdict;
  job.limits.min_samples = config.commissioning->min_samples;
  job.box_min = config.workspace.min_mm;
  job.box_max = config.workspace.max_mm;
  job.threads = threads;
  SolveRow row;
  row.threads = threads;
  const std::clock_t cpu_start = std::clock();
  row.outcome = cell::runSolve(job);
  row.cpu_s = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  const auto& result = row.outcome.solve.result;
  row.samples = static_cast<int>(row.outcome.solve.run.detections.size());
  row.error_mm = geometry::translationDistance(result.robot_T_camera, true_base_T_camera);
  row.error_deg = geometry::rotationAngleDeg(result.robot_T_camera, true_base_T_camera);
  return row;
}

void printSolve(const SolveRow& row) {
  const auto& o = row.outcome;
  const auto& j = o.judgement;
  std::printf(
      "   %3d samples, threads %-7s wall %5.2f s (calibrate %4.2f s), cpu %5.2f s, verdict %s\n",
      row.samples, row.threads == 0 ? "0 (all)" : std::to_string(row.threads).c_str(), o.seconds,
      o.solve.result.solve_seconds, row.cpu_s, verdictText(j.verdict).c_str());
  if (!o.error.empty()) std::printf("      error: %s\n", o.error.c_str());
  std::printf("      used %d, outliers %d, rms %.3f px, sigma %.3f mm %.4f deg", j.used, j.outliers,
              j.rms_px, j.sigma_mm, j.sigma_deg);
  std::printf(", vs truth %.3f mm %.4f deg\n", row.error_mm, row.error_deg);
}

class Client {
 public:
  explicit Client(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 2, 0);
    for (int i = 0; i < 200 && modbus_connect(ctx_) != 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  ~Client() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  bool read(int address, int count, std::uint16_t* out) {
    return modbus_read_registers(ctx_, address, count, out) == count;
  }
  /// One request through the handshake (robot_* all 0: solve and pick do not use it); returns
  /// the time from the write to the answer (ms), < 0 on failure; `code` gets result_code.
  double request(cell::Command command, std::uint16_t job, int* code) {
    std::uint16_t id = 0;
    if (!read(reg::kRequestId, 1, &id)) return -1;
    std::vector<std::uint16_t> words(reg::kRequestEnd - reg::kRequestBase, 0);
    words[0] = static_cast<std::uint16_t>(command);
    words[1] = job;
    words.back() = ++id;
    const int n = static_cast<int>(words.size());
    const auto start = Clock::now();
    if (modbus_write_registers(ctx_, reg::kRequestBase, n, words.data()) != n) return -1;
    std::uint16_t block[reg::kResultEnd - reg::kResultBase];
    do {
      if (Clock::now() - start > std::chrono::seconds(10)) return -1;
      std::this_thread::sleep_for(std::chrono::microseconds(500));  // a PLC polls
      if (!read(reg::kResultBase, reg::kResultEnd - reg::kResultBase, block)) return -1;
    } while (block[0] != id);
    *code = block[1];
    return ms(Clock::now() - start);
  }

 private:
  modbus_t* ctx_;
};

enum Phase { kIdle = 0, kSolving = 1, kStopped = 2 };

/// What one polling client saw, per phase (idle, solving).
struct PollLog {
  std::array<std::vector<double>, 2> read_ms;
  std::array<double, 2> heartbeat_gap_ms{};
  int failed = 0;
};

/// 100 Hz: the status block (heartbeat), the result block and the commissioning block.
void poll(int port, const std::atomic<int>& phase, PollLog& log) {
  Client client(port);
  std::uint16_t words[reg::kCommissionEnd - reg::kCommissionBase];
  const std::array<std::pair<int, int>, 3> blocks{
      {{reg::kStatusBase, reg::kStatusEnd - reg::kStatusBase},
       {reg::kResultBase, reg::kResultEnd - reg::kResultBase},
       {reg::kCommissionBase, reg::kCommissionEnd - reg::kCommissionBase}}};
  std::optional<std::uint16_t> heartbeat;
  auto changed = Clock::now();
  auto next = Clock::now();
  for (int p = phase; p != kStopped; p = phase) {
    for (const auto& [address, count] : blocks) {
      const auto t0 = Clock::now();
      if (!client.read(address, count, words)) {
        ++log.failed;
        continue;
      }
      log.read_ms[static_cast<std::size_t>(p)].push_back(ms(Clock::now() - t0));
      if (address != reg::kStatusBase || words[reg::kHeartbeat] == heartbeat) continue;
      heartbeat = words[reg::kHeartbeat];
      changed = t0;
    }
    // Largest time since the last change, checked every tick: a stall going on counts too.
    auto& gap = log.heartbeat_gap_ms[static_cast<std::size_t>(p)];
    gap = std::max(gap, ms(Clock::now() - changed));
    next += std::chrono::milliseconds(10);
    std::this_thread::sleep_until(next);
  }
}

pid_t startDaemon(const fs::path& config, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    ::dup2(fd, STDERR_FILENO);
    ::execl(PICKCELLD_BINARY, PICKCELLD_BINARY, "--config", config.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

struct DaemonRun : PollLog {    // the four clients' logs merged
  double solve_answer_ms = -1;  ///< the solve request's answer (it answers at once)
  double solve_s = 0;           ///< request written until solve_state read 2
  std::vector<double> pick_during_ms, pick_after_ms;
  int pick_failures = 0;
  std::array<std::uint16_t, reg::kCommissionEnd - reg::kCommissionBase> commissioning{};
  bool ready = false;

  void add(const PollLog& log) {
    for (std::size_t p = 0; p < 2; ++p) {
      read_ms[p].insert(read_ms[p].end(), log.read_ms[p].begin(), log.read_ms[p].end());
      heartbeat_gap_ms[p] = std::max(heartbeat_gap_ms[p], log.heartbeat_gap_ms[p]);
    }
    failed += log.failed;
  }
};

/// Picks every 250 ms until solve_state reads done (60 s at most); times them and the solve.
void solveAndPick(Client& plc, DaemonRun& run, const Clock::time_point solve_start) {
  constexpr auto done = static_cast<std::uint16_t>(cell::SolveState::kDone);
  auto last_pick = Clock::now();
  while (Clock::now() - solve_start < std::chrono::seconds(60)) {
    std::uint16_t state = 0;
    if (plc.read(reg::kSolveState, 1, &state) && state == done) break;
    if (Clock::now() - last_pick > std::chrono::milliseconds(250)) {
      int code = -1;
      const double t = plc.request(cell::Command::kLocateAndPick, 1, &code);
      if (t >= 0 && code == 0) run.pick_during_ms.push_back(t);
      if (t < 0 || code != 0) ++run.pick_failures;
      last_pick = Clock::now();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  run.solve_s = ms(Clock::now() - solve_start) / 1000;
}

/// A copy of the cell for pickcelld, its state directory holding `capture` as the capture set
/// (the daemon reopens it at start).
fs::path daemonCell(const fs::path& dir, const fs::path& capture, int port) {
  fs::create_directories(dir / "state");
  fs::copy(capture, dir / "state" / "capture", fs::copy_options::recursive);
  return writeCellConfig(dir, dir / "state", port);
}

DaemonRun runDaemon(const Options& options, const fs::path& config, int port, int samples) {
  DaemonRun run;
  const pid_t pid = startDaemon(config, config.parent_path() / "daemon.log");
  Client plc(port);
  for (int i = 0; i < 400 && !run.ready; ++i) {  // ready, with the copied capture set reopened
    std::uint16_t state = 0, count = 0;
    run.ready = plc.read(reg::kState, 1, &state) && plc.read(reg::kSampleCount, 1, &count) &&
                state == 1 && count == samples;
    if (!run.ready) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (run.ready) {
    std::atomic<int> phase{kIdle};
    std::vector<PollLog> logs(4);
    std::vector<std::thread> pollers;
    for (auto& entry : logs)
      pollers.emplace_back([&phase, &entry, port] { poll(port, phase, entry); });
    std::this_thread::sleep_for(std::chrono::seconds(options.idle_seconds));
    phase = kSolving;
    int code = -1;
    const auto solve_start = Clock::now();
    run.solve_answer_ms = plc.request(cell::Command::kSolve, 0, &code);
    if (code != 0) run.solve_answer_ms = -1;
    solveAndPick(plc, run, solve_start);
    phase = kStopped;
    for (auto& t : pollers) t.join();
    for (const auto& entry : logs) run.add(entry);
    plc.read(reg::kCommissionBase, reg::kCommissionEnd - reg::kCommissionBase,
             run.commissioning.data());
    for (std::size_t i = 0; i < std::max<std::size_t>(3, run.pick_during_ms.size()); ++i) {
      int pick_code = -1;
      const double t = plc.request(cell::Command::kLocateAndPick, 1, &pick_code);
      if (t >= 0 && pick_code == 0) run.pick_after_ms.push_back(t);
    }
  }
  ::kill(pid, SIGTERM);
  ::waitpid(pid, nullptr, 0);
  return run;
}

double commissioningReal(const DaemonRun& run, std::uint16_t address) {
  const std::size_t at = address - reg::kCommissionBase;
  return cell::decodeFloat32({run.commissioning[at], run.commissioning[at + 1]},
                             cell::WordOrder::kAbcd);
}

void printDaemonRun(const DaemonRun& run, const Options& options) {
  const char* names[2] = {"idle", "solving"};
  for (std::size_t p = 0; p < 2; ++p) {
    std::printf("   %-8s %6zu reads  %s  heartbeat gap max %5.0f ms\n", names[p],
                run.read_ms[p].size(), spread(run.read_ms[p], 3, "ms").c_str(),
                run.heartbeat_gap_ms[p]);
  }
  std::printf(
      "   (%d s idle, then the solve; per client and tick 3 FC03: status 0-8, result\n"
      "   100-118, commissioning 300-332; %d failed; target p99 <= 5 ms)\n",
      options.idle_seconds, run.failed);
  std::printf("   solve request answered in %.1f ms; solve_state 2 after %.2f s (from the PLC)\n",
              run.solve_answer_ms, run.solve_s);
  const auto verdict = run.commissioning[reg::kCalibVerdict - reg::kCommissionBase];
  std::printf("   calib_verdict %s, samples used %u, sigma %.3f mm %.4f deg\n",
              verdictText(static_cast<calibration::Verdict>(verdict)).c_str(),
              run.commissioning[reg::kCalibSamplesUsed - reg::kCommissionBase],
              commissioningReal(run, reg::kCalibSigmaMm),
              commissioningReal(run, reg::kCalibSigmaDeg));
  std::printf("   locate_and_pick during the solve: %zu ok, %d failed  %s\n",
              run.pick_during_ms.size(), run.pick_failures,
              spread(run.pick_during_ms, 1, "ms").c_str());
  std::printf("   locate_and_pick after the solve:  %zu ok            %s\n",
              run.pick_after_ms.size(), spread(run.pick_after_ms, 1, "ms").c_str());
}

struct Summary {
  double capture_p50 = 0, capture_p99 = 0;
  SolveRow solve_one, solve_all;
  DaemonRun daemon;
};

void printSummary(const Summary& s, int samples) {
  const double read_p99 = percentile(s.daemon.read_ms[kSolving], 99);
  std::printf("\nsummary\n");
  std::printf("   capture_sample without grab  p50 %.1f ms, p99 %.1f ms (target <= 100 ms: %s)\n",
              s.capture_p50, s.capture_p99, s.capture_p99 <= 100 ? "met" : "NOT met");
  std::printf("   solve of %d samples          %.2f s with 1 thread, %.2f s with all cores\n",
              samples, s.solve_one.outcome.seconds, s.solve_all.outcome.seconds);
  std::printf("   base_T_camera vs truth       %.3f mm, %.4f deg (%d samples, verdict %s)\n",
              s.solve_one.error_mm, s.solve_one.error_deg, samples,
              verdictText(s.solve_one.outcome.judgement.verdict).c_str());
  std::printf(
      "   Modbus read p99 (4 x 100 Hz) idle %.3f ms, solving %.3f ms (target <= 5 ms: %s)\n",
      percentile(s.daemon.read_ms[kIdle], 99), read_p99, read_p99 <= 5 ? "met" : "NOT met");
  std::printf("   heartbeat largest gap during the solve %.0f ms (period 100 ms)\n",
              s.daemon.heartbeat_gap_ms[kSolving]);
  std::printf("   solve seen from the PLC %.2f s; locate_and_pick meanwhile p50 %.1f ms\n",
              s.daemon.solve_s, percentile(s.daemon.pick_during_ms, 50));
}

}  // namespace

int main(int argc, char** argv) {
  int exit_code = 0;
  const std::optional<Options> options = parseOptions(argc, argv, &exit_code);
  if (!options) return exit_code;
  std::string pattern =
      (fs::temp_directory_path() / "pickcell-bench-commissioning-XXXXXX").string();
  if (::mkdtemp(pattern.data()) == nullptr) {
    std::perror("mkdtemp");
    return 1;
  }
  const fs::path dir = pattern;
  const int port = freePort();
  const DaemonConfig config = pickcell::service::loadDaemonConfig(
      writeCellConfig(dir / "inprocess", dir / "state-plan", port));
  const Transform true_base_T_camera = *config.camera.sim.base_T_camera;
  const auto& lens = config.camera.sim.intrinsics;
  std::printf("simulated cell %dx%d, %u cores, files in %s\n", lens.width, lens.height,
              std::thread::hardware_concurrency(), dir.c_str());

  Summary summary;
  std::vector<Transform> plan = plannedPoses(config, config.commissioning->plan->count);
  plan.resize(std::min<std::size_t>(plan.size(), static_cast<std::size_t>(options->pose_samples)));
  std::printf("\n1. capture_sample at %zu poses of the configured plan, in-process\n", plan.size());
  const CaptureTimes small = recordCaptures(config, config.state_directory, plan);
  printCaptures(small, plan.size());
  summary.capture_p50 = percentile(small.answer_ms, 50);
  summary.capture_p99 = percentile(small.answer_ms, 99);

  const auto poses = plannedPoses(config, options->solve_samples);
  std::printf("\n2. solve (cell::runSolve), %zu planned poses recorded the same way\n",
              poses.size());
  const CaptureTimes large = recordCaptures(config, dir / "state-solve", poses);
  std::printf("   recorded %zu (%d refused), answer without grab %s\n", large.answer_ms.size(),
              large.failed, spread(large.answer_ms, 1, "ms").c_str());
  summary.solve_one = solveOnce(config, large.capture_dir, 1, true_base_T_camera);
  printSolve(summary.solve_one);
  summary.solve_all = solveOnce(config, large.capture_dir, 0, true_base_T_camera);
  printSolve(summary.solve_all);
  printSolve(solveOnce(config, small.capture_dir, 1, true_base_T_camera));
  printSolve(solveOnce(config, small.capture_dir, 0, true_base_T_camera));

  const int samples = static_cast<int>(large.answer_ms.size());
  std::printf("\n3. pickcelld solving %d samples, 4 clients polling at 100 Hz\n", samples);
  summary.daemon =
      runDaemon(*options, daemonCell(dir / "daemon", large.capture_dir, port), port, samples);
  if (!summary.daemon.ready) {
    std::printf("   pickcelld did not become ready with %d samples; see %s\n", samples,
                (dir / "daemon" / "daemon.log").c_str());
    return 1;
  }
  printDaemonRun(summary.daemon, *options);
  printSummary(summary, samples);
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
