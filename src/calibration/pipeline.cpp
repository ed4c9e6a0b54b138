#include "calibration/pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <string>
#include <system_error>
#include <thread>
#include <utility>

#include <opencv2/core/mat.hpp>

#include "calibration/report.hpp"
#include "io/errors.hpp"
#include "vision/image_io.hpp"
#include "vision/pnp.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;

struct Loaded {
  vision::Detection detection;
  ImageSize size;
  bool read = false;
  bool reused = false;  ///< taken from the detections file
  std::uint64_t bytes = 0;
  std::uint64_t hash = 0;
  std::string error;  ///< what went wrong reading or detecting, if anything
};

// Reads one image and detects the target, or takes the cached detection of the same bytes.
void loadOne(const DatasetEntry& entry, const vision::TargetSpec& target,
             const DetectionCache* cache, Loaded& out) {
  try {
    const std::string bytes = vision::readImageFile(entry.image);
    if (cache != nullptr) {
      out.bytes = bytes.size();
      out.hash = fnv1a64(bytes);
      if (const CachedImage* hit = cache->find(out.bytes, out.hash)) {
        out.read = out.reused = true;
        out.size = {hit->width, hit->height};
        out.detection = hit->detection;
        return;
      }
    }
    const cv::Mat gray = vision::decodeGrayImage(bytes, entry.image);
    out.read = true;
    out.size = {gray.cols, gray.rows};
    out.detection = vision::detectTarget(gray, target);
  } catch (const InputError& e) {
    std::error_code ec;
    out.error = "cannot read image " + std::string(e.what()) +
                (fs::exists(entry.image, ec) ? ""
                                             : " (paths are relative to the dataset directory)");
  } catch (const std::exception& e) {
    out.error = "'" + entry.image.string() + "': " + e.what();
  }
}

// Loads and detects every image on `threads` workers (the calling thread is one of them).
std::vector<Loaded> loadAndDetect(const Dataset& dataset, const DetectionCache* cache,
                                  std::ostream* progress, int threads) {
  const std::size_t n = dataset.entries.size();
  std::vector<Loaded> loaded(n);
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::mutex progress_mutex;

  const auto work = [&] {
    for (std::size_t i = next++; i < n; i = next++) {
      loadOne(dataset.entries[i], dataset.target, cache, loaded[i]);
      const std::size_t count = ++done;
      if (progress != nullptr) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        *progress << "\rdetecting the target: " << count << "/" << n << std::flush;
      }
    }
  };
  const unsigned cores = threads > 0 ? static_cast<unsigned>(threads)
                                     : std::max(1u, std::thread::hardware_concurrency());
  const std::size_t workers = std::min<std::size_t>(cores, n);
  std::vector<std::thread> pool;
  for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (progress != nullptr && n > 0) *progress << "\n";
  return loaded;
}

// The detections of this run, in dataset order, for the detections file.
void refillCache(const Dataset& dataset, const std::vector<Loaded>& loaded,
                 DetectionCache& cache) {
  std::vector<CachedImage> images;
  for (std::size_t i = 0; i < loaded.size(); ++i) {
    const Loaded& l = loaded[i];
    images.push_back({dataset.entries[i].image_text, dataset.entries[i].image.string(), l.bytes,
                      l.hash, l.size.width, l.size.height, l.detection});
  }
  cache.images = std::move(images);
}

void recordSampleReport(const SampleReport& rep, SampleRecord* s) {
  s->status = rep.outlier ? SampleStatus::kOutlier : SampleStatus::kUsed;
  if (rep.outlier) {
    s->reason = "robot pose inconsistent with the image (" +
                report::numberText(std::round(rep.pose_error_sigma * 10) / 10) + " sigma)";
  }
  s->rms_px = rep.rms_px;
  s->max_px = rep.max_px;
  s->correction_mm = rep.pose_correction_mm;
  s->correction_deg = rep.pose_correction_deg;
  s->error_sigma = rep.pose_error_sigma;
}

}  // namespace

std::optional<ImageSize> cameraSize(const vision::CameraIntrinsics& camera) {
  return ImageSize{camera.width, camera.height};
}

DetectionRun detectAll(const Dataset& dataset, std::optional<ImageSize> expected,
                       const std::string& expected_source, std::ostream* progress, int threads,
                       DetectionCache* cache) {
  const std::vector<Loaded> loaded = loadAndDetect(dataset, cache, progress, threads);
  DetectionRun run;
  std::optional<ImageSize> common = expected;
  std::string common_source = expected_source;
  for (std::size_t i = 0; i < loaded.size(); ++i) {
    const auto& entry = dataset.entries[i];
    const Loaded& l = loaded[i];
    if (!l.error.empty()) throw InputError(dataset.poses_file, entry.line, "image", l.error);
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
    run.reused += l.reused ? 1 : 0;
  }
  if (common) run.size = *common;
  if (cache != nullptr) refillCache(dataset, loaded, *cache);
  return run;
}

std::vector<Sample> samplesFrom(const Dataset& dataset, const DetectionRun& run,
                                std::vector<int>* index) {
  std::vector<Sample> samples;
  for (std::size_t i = 0; i < run.detections.size(); ++i) {
    const auto& d = run.detections[i];
    if (!d.found) continue;
    Sample s;
    s.name = dataset.entries[i].image_text;
    s.base_T_flange = dataset.entries[i].base_T_flange;
    s.image_points = d.image_points;
    s.object_indices = d.object_indices;
    samples.push_back(std::move(s));
    if (index != nullptr) index->push_back(static_cast<int>(i));
  }
  return samples;
}

IntrinsicsMode defaultIntrinsicsMode(const Dataset& dataset) {
  if (!dataset.camera) return IntrinsicsMode::kEstimate;
  return dataset.camera->calibrated ? IntrinsicsMode::kFixed : IntrinsicsMode::kRefine;
}

Options solverOptions(const Dataset& dataset, IntrinsicsMode mode, const ImageSize& size) {
  checkIntrinsicsMode(dataset, mode);
  Options options;
  options.mount = dataset.mount;
  options.intrinsics_mode = mode;
  options.circle_radius_mm = vision::featureRadiusMm(dataset.target);
  if (dataset.camera) {
    options.initial_intrinsics = *dataset.camera;
  } else {
    options.initial_intrinsics.width = size.width;
    options.initial_intrinsics.height = size.height;
  }
  // Noise levels written in dataset.yaml are the user's knowledge of the robot: use them as given.
  if (dataset.robot_sigma_mm) options.robot_sigma_mm = *dataset.robot_sigma_mm;
  if (dataset.robot_sigma_deg) options.robot_sigma_deg = *dataset.robot_sigma_deg;
  if (dataset.robot_sigma_mm || dataset.robot_sigma_deg) options.estimate_robot_sigma = false;
  return options;
}

std::vector<std::string> solveWarnings(const Dataset& dataset, const CalibrationRecord& record) {
  std::vector<std::string> warnings;
  if (record.used < kRecommendedMinSamples) {
    char sigma[96];
    std::snprintf(sigma, sizeof sigma, "1 sigma %.3g mm %.3g deg", record.camera_sigma_mm,
                  record.camera_sigma_deg);
    warnings.push_back(dataset.poses_file + ": the calibration rests on " +
                       std::to_string(record.used) + " samples (" + std::to_string(record.total) +
                       " rows, " + std::to_string(record.detected) + " detected), " + sigma +
                       "; it needs at least " + std::to_string(kRecommendedMinSamples) +
                       " to be trustworthy, 20 to 200 are recommended (README, \"Calibrating a "
                       "cell\")");
  }
  return warnings;
}

std::string failureText(const vision::Detection& detection) {
  return detection.failure.empty() ? std::string("target not found") : detection.failure;
}

CalibrationRecord makeRecord(const Dataset& dataset, const DetectionRun& run,
                             const std::vector<int>& index, const Result& result,
                             IntrinsicsMode mode) {
  CalibrationRecord r;
  r.mount = dataset.mount;
  r.robot_T_camera = result.robot_T_camera;
  r.robot_T_target = result.robot_T_target;
  r.camera = result.camera;
  r.camera.calibrated = true;
  r.intrinsics_mode = mode;
  r.rms_px = result.rms_px;
  r.total = static_cast<int>(dataset.entries.size());
  r.detected = static_cast<int>(index.size());
  r.used = result.samples_used;
  r.outliers = result.outliers;
  r.robot_sigma_mm = result.robot_sigma_mm;
  r.robot_sigma_deg = result.robot_sigma_deg;
  r.camera_sigma_mm = result.camera_sigma_mm;
  r.camera_sigma_deg = result.camera_sigma_deg;
  r.camera_covariance = result.camera_covariance;
  r.target_covariance = result.target_covariance;
  r.solve_seconds = result.solve_seconds;
  r.iterations = result.iterations;
  std::error_code ec;
  const fs::path absolute = fs::weakly_canonical(fs::absolute(dataset.directory), ec);
  r.dataset = ec ? dataset.directory.string() : absolute.string();

  std::vector<int> sample_of_entry(dataset.entries.size(), -1);
  for (std::size_t k = 0; k < index.size(); ++k) sample_of_entry[index[k]] = static_cast<int>(k);
  for (std::size_t i = 0; i < dataset.entries.size(); ++i) {
    SampleRecord s;
    s.image = dataset.entries[i].image_text;
    const int k = sample_of_entry[i];
    if (k < 0) {
      s.status = SampleStatus::kRejected;
      s.reason = failureText(run.detections[i]);
    } else if (static_cast<std::size_t>(k) < result.samples.size()) {
      recordSampleReport(result.samples[static_cast<std::size_t>(k)], &s);
    }
    r.samples.push_back(std::move(s));
  }
  return r;
}

DatasetSolve solveDataset(const Dataset& dataset, IntrinsicsMode mode, int threads,
                          const std::atomic<bool>* cancel) {
  DatasetSolve solve;
  solve.mode = mode;
  solve.run = detectAll(dataset, dataset.camera ? cameraSize(*dataset.camera) : std::nullopt,
                        "camera.yaml", nullptr, threads);
  solve.samples = samplesFrom(dataset, solve.run, &solve.index);
  solve.options = solverOptions(dataset, mode, solve.run.size);
  solve.options.threads = std::max(0, threads);
  solve.options.cancel = cancel;
  if (static_cast<int>(solve.samples.size()) < kMinSolveSamples) {
    // Not worth a solver call; the result says what calibrate() would.
    solve.result.status = Status::kTooFewSamples;
    solve.result.mount = dataset.mount;
    solve.result.samples_total = static_cast<int>(solve.samples.size());
    solve.result.samples.resize(solve.samples.size());
    for (std::size_t k = 0; k < solve.samples.size(); ++k) {
      solve.result.samples[k].name = solve.samples[k].name;
    }
    solve.result.message = "only " + std::to_string(solve.samples.size()) + " of " +
                           std::to_string(dataset.entries.size()) +
                           " images show the target, but calibration needs at least " +
                           std::to_string(kMinSolveSamples) + "; record more views";
  } else {
    solve.result = calibrate(vision::objectPoints(dataset.target), solve.samples, solve.options);
  }
  solve.record = makeRecord(dataset, solve.run, solve.index, solve.result, mode);
  return solve;
}

}  // namespace pickcell::calibration
