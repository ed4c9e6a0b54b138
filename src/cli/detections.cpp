#include "cli/detections.hpp"

#include <system_error>

#include "calibration/detection_cache.hpp"
#include "io/errors.hpp"
#include "vision/target.hpp"

namespace pickcell::cli {

namespace fs = std::filesystem;

fs::path datasetDetectionsFile(const calibration::Dataset& dataset) {
  return calibration::detectionCachePath(dataset.directory / "calibration.yaml");
}

calibration::DetectionRun detectWithCache(const calibration::Dataset& dataset,
                                          std::optional<calibration::ImageSize> expected,
                                          const std::string& expected_source,
                                          const std::vector<fs::path>& read_files,
                                          const fs::path& write_file, const Console& console) {
  const calibration::DetectionKey key =
      calibration::detectionKey(dataset, vision::DetectorOptions{});
  calibration::DetectionCache cache{key, {}};
  std::vector<std::string> sources;
  std::error_code ec;
  for (const fs::path& file : read_files) {
    if (!fs::exists(file, ec)) continue;
    bool duplicate = false;
    for (const auto& s : sources) duplicate = duplicate || fs::equivalent(s, file, ec);
    if (duplicate) continue;
    std::string note, warning;
    calibration::DetectionCache read = calibration::readDetectionCache(
        file, key, dataset.target.pointCount(), &note, &warning);
    if (!warning.empty()) console.err << "pickcell: warning: " << warning << "\n";
    if (!note.empty() && !console.quiet) console.err << "pickcell: note: " << note << "\n";
    for (auto& image : read.images) cache.images.push_back(std::move(image));
    sources.push_back(file.string());
  }
  const calibration::DetectionRun run =
      calibration::detectAll(dataset, expected, expected_source,
                             console.err_is_terminal ? &console.err : nullptr, 0, &cache);
  const std::size_t total = dataset.entries.size();
  if (!sources.empty() && !console.quiet) {
    console.err << "pickcell: note: reused " << run.reused << " of " << total
                << " detections from " << sources.front()
                << (sources.size() > 1 ? " and " + sources.back() : std::string()) << "; detected "
                << total - static_cast<std::size_t>(run.reused) << " afresh\n";
  }
  try {
    calibration::writeDetectionCache(write_file, cache);
  } catch (const InputError& e) {
    console.err << "pickcell: warning: detections not saved: " << e.what() << "\n";
  }
  return run;
}

}  // namespace pickcell::cli
