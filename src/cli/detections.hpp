// Detection with the detections file (calibration/detection_cache.hpp) for the commands that
// read a dataset: reuse what the files hold, say how much was reused, write the file back.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "cli/commands.hpp"

namespace pickcell::cli {

/// The detections file of a dataset's default calibration file (DATASET/calibration.yaml):
/// DATASET/calibration.detections.json.
std::filesystem::path datasetDetectionsFile(const calibration::Dataset& dataset);

/// calibration::detectAll() reusing the entries of every existing file in `read_files` (a
/// corrupt one is ignored with a warning), then writing this run's detections to `write_file`
/// (a failure to write is a warning: the detections are only a cache). Notes on console.err say
/// how many were reused (not when console.quiet).
calibration::DetectionRun detectWithCache(const calibration::Dataset& dataset,
                                          std::optional<calibration::ImageSize> expected,
                                          const std::string& expected_source,
                                          const std::vector<std::filesystem::path>& read_files,
                                          const std::filesystem::path& write_file,
                                          const Console& console);

}  // namespace pickcell::cli
