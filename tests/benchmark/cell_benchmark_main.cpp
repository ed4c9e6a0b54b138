// pickcell-bench-cell: the cell service's timing and memory, measured from outside as a PLC sees
// it. Starts the real pickcelld on a 1920x1200 file-camera cell (one rendered image of the
// shipped simulated cell, decoded once, so the grab costs a copy) and reports:
//   1. trigger-to-response latency over --cycles requests (p50, p99), beside detection + PnP of
//      the same image timed alone in this process (target: p50 <= 1.2 x detection + PnP);
//   2. Modbus read latency of 4 clients polling at 100 Hz while cycles run (target: p99 <= 5 ms);
//   3. the daemon's VmRSS during --memory-cycles requests (target: flat after warm-up).
// A program, not a test: it prints numbers.
#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "service/daemon_config.hpp"
#include "cell/register_map.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"
#include "sim/render.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using pickcell::cell::reg::kRequestId;
using pickcell::cell::reg::kResultBase;
using pickcell::cell::reg::kResultEnd;

double ms(Clock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p / 100.0 * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

int freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

long vmRssKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::strtol(line.c_str() + 6, nullptr, 10);
  }
  return -1;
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
  bool write(int address, const std::vector<std::uint16_t>& w) {
    return modbus_write_registers(ctx_, address, static_cast<int>(w.size()), w.data()) ==
           static_cast<int>(w.size());
  }

  /// One locate-and-pick request; returns the trigger-to-response time (ms) or < 0 on failure.
  double cycle(int* code) {
    std::uint16_t id = 0;
    if (!read(kRequestId, 1, &id)) return -1;
    ++id;
    std::vector<std::uint16_t> words(15, 0);
    words[0] = 1;  // locate-and-pick
    words[1] = 1;  // job
    words[14] = id;
    const auto start = Clock::now();
    if (!write(200, words)) return -1;
    std::uint16_t block[kResultEnd - kResultBase];
    for (;;) {
      if (!read(kResultBase, kResultEnd - kResultBase, block)) return -1;
      if (block[0] == id) break;
      if (Clock::now() - start > std::chrono::seconds(10)) return -1;
      // A PLC polls; 1 ms adds at most 1 ms to the measured latency.
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    *code = block[1];
    return ms(Clock::now() - start);
  }

 private:
  modbus_t* ctx_;
};

}  // namespace

int main(int argc, char** argv) {
  int cycles = 200;
  int memory_cycles = 10000;
  std::string daemon = PICKCELLD_BINARY;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cycles" && i + 1 < argc) {
      cycles = std::atoi(argv[++i]);
    } else if (a == "--memory-cycles" && i + 1 < argc) {
      memory_cycles = std::atoi(argv[++i]);
    } else if (a == "--daemon" && i + 1 < argc) {
      daemon = argv[++i];
    } else {
      std::cerr << "usage: pickcell-bench-cell [--cycles N (200)] [--memory-cycles M (10000)] "
                   "[--daemon PATH]\n";
      return 2;
    }
  }

  // The scene: pose 0 of the shipped simulated cell, 1920x1200.
  const fs::path config_dir = fs::path(PICKCELL_SOURCE_DIR) / "config";
  const pickcell::service::DaemonConfig sim =
      pickcell::service::loadDaemonConfig(config_dir / "pickcelld.yaml");
  std::string pattern = (fs::temp_directory_path() / "pickcell-bench-XXXXXX").string();
  const fs::path dir = ::mkdtemp(pattern.data());
  std::mt19937_64 rng(3);
  const cv::Mat image = pickcell::sim::renderTarget(
      sim.camera.sim.intrinsics, sim.camera.sim.target, sim.camera.sim.camera_T_targets[0],
      sim.camera.sim.render, rng);
  cv::imwrite((dir / "frame.png").string(), image);
  std::printf("image %dx%d\n", image.cols, image.rows);

  // Detection + PnP alone, on the same image, in this process.
  const auto& job = sim.jobs[0];
  const auto object_points = pickcell::vision::objectPoints(job.target);
  std::vector<double> alone;
  for (int i = -5; i < 50; ++i) {  // 5 warm-up runs, not counted
    const auto t0 = Clock::now();
    const auto detection = pickcell::vision::detectTarget(image, job.target);
    const auto pnp =
        pickcell::vision::estimatePose(sim.calibration->camera, object_points, detection);
    if (i >= 0) alone.push_back(ms(Clock::now() - t0));
    if (!pnp.ok) {
      std::fprintf(stderr, "detection/PnP failed: %s %s\n", detection.failure.c_str(),
                   pnp.failure.c_str());
      return 1;
    }
  }

  // The daemon on a file camera serving that image.
  const int port = freePort();
  for (const char* name : {"sim-calibration.yaml", "work-target.yaml"}) {
    fs::copy_file(config_dir / name, dir / name);
  }
  std::ifstream in(config_dir / "pickcelld.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string config = text.str();
  const std::size_t camera_begin = config.find("camera:\n");
  const std::size_t camera_end = config.find("\n# Written by");
  config.replace(camera_begin, camera_end - camera_begin,
                 "camera:\n  driver: file\n  file: {path: frame.png}\n");
  config = std::regex_replace(config, std::regex("port: 1502"), "port: " + std::to_string(port));
  config = std::regex_replace(config, std::regex("level: info"), "level: warning");
  std::ofstream(dir / "pickcelld.yaml") << config;

  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open((dir / "daemon.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    ::dup2(fd, STDERR_FILENO);
    const std::string config_path = (dir / "pickcelld.yaml").string();
    ::execl(daemon.c_str(), daemon.c_str(), "--config", config_path.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  Client plc(port);
  for (int i = 0; i < 400; ++i) {
    std::uint16_t state = 0;
    if (plc.read(2, 1, &state) && state == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  // 1. Trigger-to-response latency.
  std::vector<double> latency;
  int failures = 0;
  for (int i = 0; i < cycles; ++i) {
    int code = -1;
    const double t = plc.cycle(&code);
    if (t < 0 || code != 0) {
      ++failures;
      continue;
    }
    latency.push_back(t);
  }
  const double p50_alone = percentile(alone, 50);
  std::printf("\n1. trigger-to-response over %d cycles (%d failed)\n", cycles, failures);
  std::printf("   cycle   p50 %7.1f ms  p99 %7.1f ms  max %7.1f ms\n", percentile(latency, 50),
              percentile(latency, 99), percentile(latency, 100));
  std::printf("   detection + PnP alone: p50 %7.1f ms  p99 %7.1f ms (50 runs)\n", p50_alone,
              percentile(alone, 99));
  std::printf("   ratio p50 cycle / p50 detection+PnP = %.3f (target <= 1.2)\n",
              percentile(latency, 50) / p50_alone);

  // 2. Read latency of 4 clients at 100 Hz while cycles run.
  std::atomic<bool> stop{false};
  std::vector<std::vector<double>> reads(4);
  std::vector<std::thread> pollers;
  for (int c = 0; c < 4; ++c) {
    pollers.emplace_back([&, c] {
      Client poller(port);
      std::uint16_t block[kResultEnd - kResultBase];
      auto next = Clock::now();
      while (!stop) {
        const auto t0 = Clock::now();
        if (poller.read(kResultBase, kResultEnd - kResultBase, block)) {
          reads[static_cast<std::size_t>(c)].push_back(ms(Clock::now() - t0));
        }
        next += std::chrono::milliseconds(10);
        std::this_thread::sleep_until(next);
      }
    });
  }
  std::vector<double> loaded_latency;
  const int loaded_cycles = std::max(20, cycles / 2);
  for (int i = 0; i < loaded_cycles; ++i) {
    int code = -1;
    const double t = plc.cycle(&code);
    if (t >= 0 && code == 0) loaded_latency.push_back(t);
  }
  stop = true;
  for (auto& t : pollers) t.join();
  std::vector<double> all_reads;
  for (const auto& r : reads) all_reads.insert(all_reads.end(), r.begin(), r.end());
  std::printf("\n2. 4 clients polling the result block at 100 Hz during %d cycles: %zu reads\n",
              loaded_cycles, all_reads.size());
  std::printf("   read    p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms (target p99 <= 5 ms)\n",
              percentile(all_reads, 50), percentile(all_reads, 99), percentile(all_reads, 100));
  std::printf("   cycle under polling: p50 %7.1f ms  p99 %7.1f ms\n",
              percentile(loaded_latency, 50), percentile(loaded_latency, 99));

  // 3. Memory over many cycles.
  std::printf("\n3. daemon VmRSS over %d cycles\n", memory_cycles);
  const long rss_start = vmRssKb(pid);
  std::printf("   after %d cycles (warm-up): %ld kB\n", cycles + loaded_cycles, rss_start);
  const auto t_memory = Clock::now();
  const int step = std::max(1, memory_cycles / 10);
  long rss_first = -1;
  long rss_last = -1;
  for (int i = 1; i <= memory_cycles; ++i) {
    int code = -1;
    plc.cycle(&code);
    if (i % step == 0) {
      const long rss = vmRssKb(pid);
      if (rss_first < 0) rss_first = rss;
      rss_last = rss;
      std::printf("   cycle %6d: %ld kB  (%.1f cycles/s)\n", i, rss,
                  i / std::chrono::duration<double>(Clock::now() - t_memory).count());
    }
  }
  if (rss_first > 0) {
    std::printf("   growth from the first to the last checkpoint: %+ld kB\n", rss_last - rss_first);
  }

  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::printf("\ndaemon exit code %d\n", WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
