#include "cli/detection.hpp"

#include <atomic>
#include <mutex>
#include <string>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "io/errors.hpp"

namespace pickcell::cli {
namespace {

struct Loaded {
  vision::Detection detection;
  ImageSize size;
  bool read = false;
  std::string error;  ///< an exception from the detector, if any
};

}  // namespace

DetectionRun detectAll(const calibration::Dataset& dataset, std::optional<ImageSize> expected,
                       const std::string& expected_source, std::ostream* progress) {
  const std::size_t n = dataset.entries.size();
  std::vector<Loaded> loaded(n);
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::mutex progress_mutex;

  const auto work = [&] {
    for (std::size_t i = next++; i < n; i = next++) {
      Loaded& out = loaded[i];
      try {
        const cv::Mat gray = cv::imread(dataset.entries[i].image.string(), cv::IMREAD_GRAYSCALE);
        if (!gray.empty()) {
          out.read = true;
          out.size = {gray.cols, gray.rows};
          out.detection = vision::detectTarget(gray, dataset.target);
        }
      } catch (const std::exception& e) {
        out.error = e.what();
      }
      const std::size_t count = ++done;
      if (progress != nullptr) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        *progress << "\rdetecting the target: " << count << "/" << n << std::flush;
      }
    }
  };
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t workers = std::min<std::size_t>(cores, n);
  std::vector<std::thread> threads;
  for (std::size_t w = 1; w < workers; ++w) threads.emplace_back(work);
  work();
  for (auto& t : threads) t.join();
  if (progress != nullptr && n > 0) *progress << "\n";

  DetectionRun run;
  std::optional<ImageSize> common = expected;
  std::string common_source = expected_source;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& entry = dataset.entries[i];
    const Loaded& l = loaded[i];
    if (!l.error.empty()) {
      throw InputError(dataset.poses_file, entry.line, "image",
                       "'" + entry.image.string() + "': " + l.error);
    }
    if (!l.read) {
      throw InputError(dataset.poses_file, entry.line, "image",
                       "cannot read image '" + entry.image.string() +
                           "' (missing or not an image file; paths are relative to the dataset "
                           "directory)");
    }
    if (!common) {
      common = l.size;
      common_source = "the first image";
    } else if (common->width != l.size.width || common->height != l.size.height) {
      throw InputError(dataset.poses_file, entry.line, "image",
                       "image '" + entry.image.string() + "' is " + std::to_string(l.size.width) +
                           "x" + std::to_string(l.size.height) + ", expected " +
                           std::to_string(common->width) + "x" + std::to_string(common->height) +
                           " (" + common_source + ")");
    }
    run.detections.push_back(l.detection);
  }
  if (common) run.size = *common;
  return run;
}

std::vector<calibration::Sample> samplesFrom(const calibration::Dataset& dataset,
                                             const DetectionRun& run, std::vector<int>* index) {
  std::vector<calibration::Sample> samples;
  for (std::size_t i = 0; i < run.detections.size(); ++i) {
    const auto& d = run.detections[i];
    if (!d.found) continue;
    calibration::Sample s;
    s.name = dataset.entries[i].image_text;
    s.base_T_flange = dataset.entries[i].base_T_flange;
    s.image_points = d.image_points;
    s.object_indices = d.object_indices;
    samples.push_back(std::move(s));
    if (index != nullptr) index->push_back(static_cast<int>(i));
  }
  return samples;
}

}  // namespace pickcell::cli
