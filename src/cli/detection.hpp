// Loads and detects the dataset's images in parallel on all cores.
#pragma once

#include <optional>
#include <ostream>
#include <vector>

#include "calibration/dataset.hpp"
#include "calibration/handeye.hpp"
#include "vision/detector.hpp"

namespace pickcell::cli {

struct ImageSize {
  int width = 0;
  int height = 0;
};

struct DetectionRun {
  std::vector<vision::Detection> detections;  ///< per dataset entry, in order
  ImageSize size;                             ///< common size of all images
};

/// Reads every image (greyscale) and detects the target, on worker threads over a shared
/// index. An image that cannot be read, or whose size differs from `expected` (or from the other
/// images), is a pickcell::InputError naming poses.csv:line and the path. `progress` (may be
/// null) gets a one-line counter, for terminals.
DetectionRun detectAll(const calibration::Dataset& dataset, std::optional<ImageSize> expected,
                       const std::string& expected_source, std::ostream* progress);

/// The calibration samples for the detected entries (input order); `index` gets, per sample, its
/// entry index.
std::vector<calibration::Sample> samplesFrom(const calibration::Dataset& dataset,
                                             const DetectionRun& run, std::vector<int>* index);

}  // namespace pickcell::cli
