// What one cycle record costs the records writer, step by step, timed in this process at normal
// priority: the two PNG encodes of a frame (as service/cycle_records.cpp makes them), and adding
// records to a full ring (1000 records) with the atomic, fsynced writes the daemon uses.
#pragma once

#include <filesystem>

#include <opencv2/core.hpp>

#include "service/daemon_config.hpp"

namespace pickcell::bench {

/// Prints the costs; works in `scratch` (created, left for the caller to remove).
void printRecordCosts(const service::DaemonConfig& sim, const cv::Mat& image,
                      const std::filesystem::path& scratch);

}  // namespace pickcell::bench
