// Rendering and detecting a synthetic cell's samples on worker threads: what the benchmarks and
// the tests that calibrate from rendered images all do.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "sim/synth_cell.hpp"
#include "vision/detector.hpp"

namespace pickcell::sim {

std::vector<vision::Detection> renderAndDetect(const CellRenderer& renderer,
                                               const std::vector<SyntheticSample>& samples,
                                               const vision::TargetSpec& target, int threads,
                                               double* detect_seconds) {
  using Clock = std::chrono::steady_clock;
  std::vector<vision::Detection> detections(samples.size());
  std::vector<double> seconds(samples.size(), 0.0);
  std::atomic<std::size_t> next{0};
  const unsigned workers = threads > 0 ? static_cast<unsigned>(threads)
                                       : std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned w = 0; w < workers; ++w) {
    pool.emplace_back([&] {
      for (std::size_t i = next++; i < samples.size(); i = next++) {
        const cv::Mat image = renderer.render(samples[i]);
        const auto start = Clock::now();
        detections[i] = vision::detectTarget(image, target);
        seconds[i] = std::chrono::duration<double>(Clock::now() - start).count();
      }
    });
  }
  for (auto& t : pool) t.join();
  if (detect_seconds != nullptr) {
    *detect_seconds = 0;
    for (double s : seconds) *detect_seconds += s;
  }
  return detections;
}

}  // namespace pickcell::sim
