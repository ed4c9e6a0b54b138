// From a dataset directory to a calibration record: load and detect every image, turn the
// detections into samples, solve, and fill the record the calibration file holds. This is what
// `pickcell calibrate DIR` does, without its printing, so the daemon can run the same steps in a
// background worker.
//
// Errors: an unreadable image or one of another size is bad input (pickcell::InputError naming
// poses.csv:line and the path); a target that is not found only leaves the image out; a solve
// that does not succeed is reported in Result::status, never thrown.
#pragma once

#include <atomic>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/detection_cache.hpp"
#include "calibration/handeye.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"

namespace pickcell::calibration {

/// The fewest detected views calibrate() can work from (it needs 6 to estimate intrinsics and
/// says so in its status).
constexpr int kMinSolveSamples = 3;

struct ImageSize {
  int width = 0;
  int height = 0;
};

/// The image size the intrinsics were made for.
std::optional<ImageSize> cameraSize(const vision::CameraIntrinsics& camera);

struct DetectionRun {
  std::vector<vision::Detection> detections;  ///< per dataset entry, in order
  ImageSize size;                             ///< common size of all images
  int reused = 0;  ///< detections taken from the detections file
};

/// Reads every image (greyscale) and detects the target, on `threads` worker threads over a
/// shared index (0: all cores; the daemon passes 1 to leave the other cores to its servers).
/// An image that cannot be read, or whose size differs from `expected` (or from the other
/// images), is a pickcell::InputError naming poses.csv:line and the path; `expected_source`
/// names where `expected` came from, for that message. `progress` (may be null) gets a one-line
/// counter, for terminals. With a `cache` (may be null; its key must be detectionKey() of the
/// dataset and vision::DetectorOptions{}, the options used here), an image whose bytes it holds
/// is not decoded nor detected again; afterwards the cache holds this run's images (write it
/// with writeDetectionCache) and DetectionRun::reused says how many came from it.
DetectionRun detectAll(const Dataset& dataset, std::optional<ImageSize> expected,
                       const std::string& expected_source, std::ostream* progress, int threads = 0,
                       DetectionCache* cache = nullptr);

/// The calibration samples for the detected entries (input order); `index` (may be null) gets,
/// per sample, its entry index.
std::vector<Sample> samplesFrom(const Dataset& dataset, const DetectionRun& run,
                                std::vector<int>* index);

/// The intrinsics mode when none is asked for: estimate without camera.yaml, fixed when it says
/// calibrated: true, refine when it says calibrated: false.
IntrinsicsMode defaultIntrinsicsMode(const Dataset& dataset);

/// The solver options for the dataset: its mount, camera.yaml (or just the image size), and the
/// robot noise of dataset.yaml, which is then used as given instead of estimated. Throws
/// pickcell::InputError for a mode camera.yaml does not allow (checkIntrinsicsMode).
Options solverOptions(const Dataset& dataset, IntrinsicsMode mode, const ImageSize& size);

/// Below this many samples in the solution a calibration is not trustworthy (the research
/// report's 4-pose solve: 1 sigma 7.5 mm); commissioning's min_samples default is the same.
constexpr int kRecommendedMinSamples = 15;

/// What a user should read before trusting a successful solve, one sentence each (pickcell
/// calibrate prints them as "pickcell: warning: ..."): a solution resting on fewer than
/// kRecommendedMinSamples samples, naming poses.csv, the counts, the 1 sigma and what is
/// recommended. Empty when there is nothing to say.
std::vector<std::string> solveWarnings(const Dataset& dataset, const CalibrationRecord& record);

/// Why an image was left out: the detector's reason, or "target not found".
std::string failureText(const vision::Detection& detection);

/// The calibration file's content for a solve: `index` maps samples to dataset entries (from
/// samplesFrom) and `result` is calibrate()'s on those samples. Undetected entries are listed
/// as rejected with the reason, outliers with their error in sigmas.
CalibrationRecord makeRecord(const Dataset& dataset, const DetectionRun& run,
                             const std::vector<int>& index, const Result& result,
                             IntrinsicsMode mode);

/// Everything one solve of a dataset produced.
struct DatasetSolve {
  DetectionRun run;
  std::vector<Sample> samples;  ///< the detected entries, in input order
  std::vector<int> index;       ///< per sample, its dataset entry
  IntrinsicsMode mode = IntrinsicsMode::kFixed;
  Options options;
  Result result;
  /// The file's content. Only a result with status kSuccess is a calibration; otherwise the
  /// record still lists the images left out and why.
  CalibrationRecord record;
};

/// Detects (expecting camera.yaml's image size when there is one), builds the samples and
/// calibrates with `threads` threads for both (0: all cores). Throws pickcell::InputError only
/// for what detectAll() throws. With fewer than kMinSolveSamples detected views the solver is
/// not called: result.status is kTooFewSamples and result.message says how many were found.
/// `cancel` (may be null) stops the solve early (result.status kCancelled), see Options::cancel.
DatasetSolve solveDataset(const Dataset& dataset, IntrinsicsMode mode, int threads,
                          const std::atomic<bool>* cancel = nullptr);

}  // namespace pickcell::calibration
