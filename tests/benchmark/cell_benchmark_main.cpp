// pickcell-bench-cell: the cell service's timing and memory, measured from outside as a PLC sees
// it, and what the cycle records and the status page cost. Starts two real pickcelld on a
// 1920x1200 file-camera cell (one rendered image of the shipped simulated cell, decoded once, so
// the grab costs a copy): one with `records: {enabled: false}` and `http.port: 0`, one with the
// default records (keep_successes 20) and the status server, which a browser-like client polls
// for /status.json once per second (and fetches the overlays the page shows). One request in
// --failure-every asks for a job whose target is not in view (target_not_found, image kept), so
// the records writer encodes failures' PNGs too. Reports:
//   1. trigger-to-response latency, the two daemons in alternating blocks (so a busy machine
//      weighs on both alike), beside detection + PnP of the same image timed alone in this
//      process (targets: p50 off <= 1.2 x detection + PnP; p50 on <= 1.1 x p50 off), and the
//      Modbus read latency of 4 clients polling at 100 Hz meanwhile (target: p99 <= 5 ms);
//   2. the records-on daemon's VmRSS over --memory-cycles requests (target: flat after
//      warm-up; the slope in kB per 1000 cycles);
//   3. the records written and dropped (SIGUSR1's status line, /status.json, the directory);
//   4. what one record costs the writer (PNG encodes, fsynced writes into a full ring).
// A program, not a test: it prints numbers.
#include <signal.h>
#include <stdlib.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cell/register_map.hpp"
#include "cell_bench_daemon.hpp"
#include "records_cost.hpp"
#include "service/daemon_config.hpp"
#include "sim/render.hpp"
#include "status_poller.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace {

namespace fs = std::filesystem;
using pickcell::bench::Clock;
using pickcell::bench::Daemon;
using pickcell::bench::ModbusClient;
using pickcell::bench::ms;
using pickcell::bench::percentile;
using pickcell::cell::reg::kResultBase;
using pickcell::cell::reg::kResultEnd;
constexpr int kSuccess = 0;
constexpr int kTargetNotFound = static_cast<int>(pickcell::cell::ResultCode::kTargetNotFound);

struct Options {
  int cycles = 200;  // per daemon, over all rounds
  int rounds = 4;
  int memory_cycles = 5000;  // about 2.5 min at 1920x1200; the budget asks for 10,000
  int failure_every = 10;
  std::string daemon = PICKCELLD_BINARY;
};

bool parseOptions(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    int* value = a == "--cycles"          ? &o.cycles
                 : a == "--rounds"        ? &o.rounds
                 : a == "--memory-cycles" ? &o.memory_cycles
                 : a == "--failure-every" ? &o.failure_every
                                          : nullptr;
    if (value && i + 1 < argc) {
      *value = std::atoi(argv[++i]);
    } else if (a == "--daemon" && i + 1 < argc) {
      o.daemon = argv[++i];
    } else {
      return false;
    }
  }
  return o.cycles > 0 && o.rounds > 0 && o.memory_cycles >= 0 && o.failure_every >= 0;
}

std::string loadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string one, five;
  in >> one >> five;
  return one + " (1 min), " + five + " (5 min)";
}

/// One daemon's numbers: cycle times by outcome, Modbus reads, requests sent.
struct Measured {
  std::vector<double> success_ms;
  std::vector<double> failure_ms;
  std::vector<double> read_ms;
  int requests = 0;    // sent, warm-up included (each one is a record)
  int unexpected = 0;  // no answer, or not the code the job gives
};

std::uint16_t jobFor(int request, int failure_every) {
  const bool fail = failure_every > 0 && request % failure_every == failure_every - 1;
  return fail ? Daemon::kJobNotInView : 1;
}

void runCycle(ModbusClient& plc, int failure_every, Measured& m, bool count) {
  const std::uint16_t job = jobFor(m.requests++, failure_every);
  const int expected = job == 1 ? kSuccess : kTargetNotFound;
  int code = -1;
  const double t = plc.cycle(job, &code);
  if (t < 0 || code != expected) {
    ++m.unexpected;
  } else if (count) {
    (code == kSuccess ? m.success_ms : m.failure_ms).push_back(t);
  }
}

/// n cycles while 4 HMI clients read the result block at 100 Hz.
void runBlock(const Daemon& daemon, ModbusClient& plc, int n, int failure_every, Measured& m) {
  std::atomic<bool> stop{false};
  std::vector<std::vector<double>> reads(4);
  std::vector<std::thread> pollers;
  for (std::size_t c = 0; c < reads.size(); ++c) {
    pollers.emplace_back([&, c] {
      ModbusClient hmi(daemon.modbusPort());
      std::uint16_t block[kResultEnd - kResultBase];
      auto next = Clock::now();
      while (!stop) {
        const auto t0 = Clock::now();
        if (hmi.read(kResultBase, kResultEnd - kResultBase, block)) {
          reads[c].push_back(ms(Clock::now() - t0));
        }
        next += std::chrono::milliseconds(10);
        std::this_thread::sleep_until(next);
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // all four connected
  for (int i = 0; i < n; ++i) runCycle(plc, failure_every, m, true);
  stop = true;
  for (auto& t : pollers) t.join();
  for (const auto& r : reads) m.read_ms.insert(m.read_ms.end(), r.begin(), r.end());
}

long recordsDropped(const std::string& status_json) {
  const auto status = nlohmann::json::parse(status_json, nullptr, false);
  if (!status.is_object() || !status.value("records_dropped", nlohmann::json()).is_number()) {
    return -1;
  }
  return status["records_dropped"].get<long>();
}

/// Until the records writer has written or dropped a record for every request (at most 20 s),
/// so the next block of the other daemon does not share the machine with it; seconds waited.
double waitForWriter(const Daemon& daemon, const pickcell::bench::StatusPoller& page,
                     int requests) {
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::seconds(20)) {
    const long dropped = std::max(0L, recordsDropped(page.fetchStatus()));
    if (pickcell::bench::scanRecords(daemon.recordsDirectory()).max_id + dropped >= requests) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Pose 0 of the simulated cell as its sim camera renders it, written to `path` (file camera).
cv::Mat writeScene(const pickcell::service::DaemonConfig& sim, const fs::path& path) {
  std::mt19937_64 rng(3);
  const cv::Mat image = pickcell::sim::renderTarget(
      sim.camera.sim.intrinsics, sim.camera.sim.target, sim.camera.sim.camera_T_targets[0],
      sim.camera.sim.render, rng);
  cv::imwrite(path.string(), image);
  return image;
}

/// Detection + PnP of the image in this process, 50 runs after 5 warm-up runs; empty on failure.
std::vector<double> timeAlone(const pickcell::service::DaemonConfig& sim, const cv::Mat& image) {
  const auto& job = sim.jobs[0];
  const auto object_points = pickcell::vision::objectPoints(job.target);
  std::vector<double> alone;
  for (int i = -5; i < 50; ++i) {
    const auto t0 = Clock::now();
    const auto detection = pickcell::vision::detectTarget(image, job.target);
    const auto pnp =
        pickcell::vision::estimatePose(sim.calibration->camera, object_points, detection);
    if (i >= 0) alone.push_back(ms(Clock::now() - t0));
    if (!pnp.ok) {
      std::fprintf(stderr, "detection/PnP failed: %s %s\n", detection.failure.c_str(),
                   pnp.failure.c_str());
      return {};
    }
  }
  return alone;
}

void printLatency(const Measured& off, const Measured& on, const std::vector<double>& alone) {
  const auto row = [](const char* what, const std::vector<double>& a,
                      const std::vector<double>& b, double p, const char* format) {
    std::printf("   %-28s", what);
    std::printf(format, percentile(a, p));
    std::printf(format, percentile(b, p));
    std::printf("\n");
  };
  std::printf("   %-28s%14s%14s\n", "", "records off", "records on");
  std::printf("   %-28s%14zu%14zu\n", "success cycles", off.success_ms.size(),
              on.success_ms.size());
  row("  p50 ms", off.success_ms, on.success_ms, 50, "%14.1f");
  row("  p99 ms", off.success_ms, on.success_ms, 99, "%14.1f");
  row("  max ms", off.success_ms, on.success_ms, 100, "%14.1f");
  std::printf("   %-28s%14zu%14zu\n", "target_not_found cycles", off.failure_ms.size(),
              on.failure_ms.size());
  row("  p50 ms", off.failure_ms, on.failure_ms, 50, "%14.1f");
  row("  p99 ms", off.failure_ms, on.failure_ms, 99, "%14.1f");
  std::printf("   %-28s%14d%14d\n", "unanswered or wrong code", off.unexpected, on.unexpected);
  std::printf("   %-28s%14zu%14zu\n", "Modbus reads", off.read_ms.size(), on.read_ms.size());
  row("  p50 ms", off.read_ms, on.read_ms, 50, "%14.3f");
  row("  p99 ms (target <= 5)", off.read_ms, on.read_ms, 99, "%14.3f");
  row("  max ms", off.read_ms, on.read_ms, 100, "%14.3f");
  const double p50_off = percentile(off.success_ms, 50);
  std::printf("   success p50 records on / off = %.3f (target <= 1.1)\n",
              percentile(on.success_ms, 50) / p50_off);
  std::printf("   success p99 records on / off = %.3f\n",
              percentile(on.success_ms, 99) / percentile(off.success_ms, 99));
  std::printf("   detection + PnP alone: p50 %.1f ms, p99 %.1f ms (50 runs); "
              "p50 records off / alone = %.3f (target <= 1.2)\n",
              percentile(alone, 50), percentile(alone, 99), p50_off / percentile(alone, 50));
}

/// 1. Latency: the two daemons in alternating blocks, after 20 warm-up requests each.
void latencyPhase(const Daemon& off, const Daemon& on, ModbusClient& plc_off, ModbusClient& plc_on,
                  const pickcell::bench::StatusPoller& page, const Options& o,
                  const std::vector<double>& alone, Measured& m_off, Measured& m_on) {
  for (int i = 0; i < 20; ++i) {
    runCycle(plc_off, o.failure_every, m_off, false);
    runCycle(plc_on, o.failure_every, m_on, false);
  }
  double writer_wait_s = waitForWriter(on, page, m_on.requests);
  const int per_block = std::max(1, o.cycles / o.rounds);
  std::vector<double> round_ratios;  // a busy machine shows as their spread
  for (int r = 0; r < o.rounds; ++r) {
    const std::size_t from_off = m_off.success_ms.size();
    const std::size_t from_on = m_on.success_ms.size();
    runBlock(off, plc_off, per_block, o.failure_every, m_off);
    runBlock(on, plc_on, per_block, o.failure_every, m_on);
    writer_wait_s = std::max(writer_wait_s, waitForWriter(on, page, m_on.requests));
    const auto tail = [](const std::vector<double>& v, std::size_t from) {
      return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(from), v.end());
    };
    round_ratios.push_back(percentile(tail(m_on.success_ms, from_on), 50) /
                           percentile(tail(m_off.success_ms, from_off), 50));
  }
  std::printf("\n1. trigger-to-response, %d rounds of %d requests on each daemon in turn, 1 in %d "
              "target_not_found; 4 clients reading the result block at 100 Hz meanwhile\n",
              o.rounds, per_block, o.failure_every);
  printLatency(m_off, m_on, alone);
  std::printf("   per round, success p50 on / off: min %.3f, median %.3f, max %.3f\n",
              percentile(round_ratios, 0), percentile(round_ratios, 50),
              percentile(round_ratios, 100));
  std::printf("   records writer done at most %.1f s after a records-on block\n", writer_wait_s);
}

/// Least-squares slope of rss over cycles, in kB per 1000 cycles.
double slopePer1000(const std::vector<std::pair<int, long>>& points) {
  if (points.size() < 2) return 0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [x, y] : points) {
    sx += x;
    sy += static_cast<double>(y);
    sxx += static_cast<double>(x) * x;
    sxy += static_cast<double>(x) * static_cast<double>(y);
  }
  const double n = static_cast<double>(points.size());
  const double denominator = n * sxx - sx * sx;
  return denominator == 0 ? 0 : 1000.0 * (n * sxy - sx * sy) / denominator;
}

/// The records-on daemon over `cycles` more requests: VmRSS at 20 checkpoints.
void memoryPhase(const Daemon& daemon, ModbusClient& plc, const Options& o, Measured& m,
                 long rss_at_ready) {
  std::printf("\n2. records-on daemon (browser polling) over %d more requests, 1 in %d "
              "target_not_found: VmRSS\n",
              o.memory_cycles, o.failure_every);
  std::printf("   at ready: %ld kB; after the latency blocks (%d requests): %ld kB\n",
              rss_at_ready, m.requests, pickcell::bench::vmRssKb(daemon.pid()));
  Measured phase;
  phase.requests = m.requests;
  const int step = std::max(1, o.memory_cycles / 20);
  const int warm_up = std::max(step, o.memory_cycles / 10);
  std::vector<std::pair<int, long>> after_warm_up;
  const auto t0 = Clock::now();
  for (int i = 1; i <= o.memory_cycles; ++i) {
    runCycle(plc, o.failure_every, phase, true);
    if (i % step != 0) continue;
    const long rss = pickcell::bench::vmRssKb(daemon.pid());
    if (i >= warm_up) after_warm_up.emplace_back(i, rss);
    std::printf("   request %6d: %ld kB  (%.1f requests/s)\n", i, rss,
                i / std::chrono::duration<double>(Clock::now() - t0).count());
  }
  m.requests = phase.requests;
  m.unexpected += phase.unexpected;
  if (after_warm_up.size() >= 2) {
    std::printf("   after warm-up (request %d): %ld kB; end: %ld kB; %+ld kB; slope %+.1f kB per "
                "1000 requests (least squares over %zu checkpoints; target: flat)\n",
                after_warm_up.front().first, after_warm_up.front().second,
                after_warm_up.back().second,
                after_warm_up.back().second - after_warm_up.front().second,
                slopePer1000(after_warm_up), after_warm_up.size());
  }
  std::printf("   cycles meanwhile: success p50 %.1f ms, p99 %.1f ms; target_not_found p50 %.1f "
              "ms; %d unanswered or wrong code\n",
              percentile(phase.success_ms, 50), percentile(phase.success_ms, 99),
              percentile(phase.failure_ms, 50), phase.unexpected);
}

void printRecords(Daemon& daemon, const pickcell::bench::StatusPoller& page, int requests) {
  const auto summary = page.summary();
  const std::string status = page.fetchStatus();
  const auto on_disk = pickcell::bench::scanRecords(daemon.recordsDirectory());
  std::printf("\n3. records-on daemon after %d requests\n", requests);
  std::printf("   SIGUSR1: %s\n", daemon.statusLine().c_str());
  std::printf("   /status.json records_dropped %ld\n", recordsDropped(status));
  std::printf("   records/: %d JSON, %d PNG, %.1f MB, highest id %ld\n", on_disk.json,
              on_disk.png, static_cast<double>(on_disk.bytes) / 1e6, on_disk.max_id);
  std::printf("   of these: %d failures (%d with images), %d with an image_note, %d successes "
              "saying 0 detected points\n",
              on_disk.failures, on_disk.failures_with_images, on_disk.image_notes,
              on_disk.successes_without_points);
  std::printf("   browser: %d polls of /status.json (%d failed), p50 %.1f ms, max %.1f ms; "
              "%d PNGs fetched (%d not found)\n",
              summary.polls, summary.errors, percentile(summary.status_ms, 50),
              percentile(summary.status_ms, 100), summary.images, summary.image_errors);
  const auto json = nlohmann::json::parse(status, nullptr, false);
  if (json.is_object()) {
    std::printf("   /status.json counts %s, cycle_ms %s\n", json["counts"].dump().c_str(),
                json["cycle_ms"].dump().c_str());
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (!parseOptions(argc, argv, o)) {
    std::cerr << "usage: pickcell-bench-cell [--cycles N (200, per configuration)] [--rounds R "
                 "(4)] [--memory-cycles M (5000)] [--failure-every F (10; 0: none)] "
                 "[--daemon PATH]\n";
    return 2;
  }
  ::signal(SIGPIPE, SIG_IGN);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress shows when the output is a file
  const fs::path config_dir = fs::path(PICKCELL_SOURCE_DIR) / "config";
  const pickcell::service::DaemonConfig sim =
      pickcell::service::loadDaemonConfig(config_dir / "pickcelld.yaml");
  std::string pattern = (fs::temp_directory_path() / "pickcell-bench-XXXXXX").string();
  const fs::path dir = ::mkdtemp(pattern.data());
  const cv::Mat image = writeScene(sim, dir / "frame.png");
  std::printf("image %dx%d; load average at start %s\n", image.cols, image.rows,
              loadAverage().c_str());
  const std::vector<double> alone = timeAlone(sim, image);
  if (alone.empty()) return 1;

  pickcell::bench::DaemonSetup setup{o.daemon, config_dir, dir, "records-off", false, 0};
  Daemon off(setup);
  setup.name = "records-on";
  setup.records = true;
  setup.http_port = pickcell::bench::freePort();
  Daemon on(setup);
  ModbusClient plc_off(off.modbusPort());
  ModbusClient plc_on(on.modbusPort());
  for (const Daemon* d : {&off, &on}) {
    ModbusClient& plc = d == &off ? plc_off : plc_on;
    if (!plc.waitReady(std::chrono::seconds(30))) {
      std::fprintf(stderr, "pickcelld did not become ready:\n%s\n", d->log().c_str());
      std::error_code ec;
      fs::remove_all(dir, ec);
      return 1;
    }
  }
  const long rss_ready_off = pickcell::bench::vmRssKb(off.pid());
  const long rss_ready_on = pickcell::bench::vmRssKb(on.pid());
  pickcell::bench::StatusPoller page(on.httpPort());

  Measured m_off, m_on;
  latencyPhase(off, on, plc_off, plc_on, page, o, alone, m_off, m_on);
  std::printf("   VmRSS at ready / after the blocks: records off %ld / %ld kB, on %ld / %ld kB\n",
              rss_ready_off, pickcell::bench::vmRssKb(off.pid()), rss_ready_on,
              pickcell::bench::vmRssKb(on.pid()));
  const int exit_off = off.stop();

  memoryPhase(on, plc_on, o, m_on, rss_ready_on);
  // The counts below add up to the requests only once the writer has caught up.
  const double drained = waitForWriter(on, page, m_on.requests);
  printRecords(on, page, m_on.requests);
  std::printf("   (counted after the writer caught up: %.1f s after the last answer)\n", drained);
  std::printf("   load average at end %s\n", loadAverage().c_str());
  const int exit_on = on.stop();
  std::printf("   daemon exit codes: records off %d, records on %d\n", exit_off, exit_on);
  pickcell::bench::printRecordCosts(sim, image, dir / "cost");
  std::error_code ec;
  fs::remove_all(dir, ec);
  return m_off.unexpected + m_on.unexpected > 0 || exit_off != 0 || exit_on != 0 ? 1 : 0;
}
