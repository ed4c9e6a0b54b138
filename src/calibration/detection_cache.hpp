// The detections file: what `pickcell calibrate` found in each image, kept beside the calibration
// file so that verify, leave-one-out, detect and a re-run with other solver options do not detect
// again. An entry is reused only when the image file's length and content hash, the target and
// the detector settings are all the same; anything else is detected afresh.
//
// Content hash: FNV-1a 64 of the file's bytes (fast and portable; it tells changed files apart,
// it is no defence against crafted collisions). Target: FNV-1a 64 of target.yaml's bytes, so
// every key counts, including ones added later. Detector: its options and the running pickcell
// executable's size and modification time, so an updated or rebuilt pickcell detects afresh.
//
// Format (JSON, written atomically): {format: "pickcell-detections-1", target_hash, detector,
// images: [{image, path, bytes, fnv1a64, width, height, found, failure, search_level,
// image_points: [[u, v], ...], object_indices}]}, hashes as 16 hex digits. A file made for
// another target or detector (or without target_hash: older files) is set aside with a note,
// before its entries are checked against the target. A file that does not parse, has another
// format or holds an impossible entry is ignored as a whole, with a warning.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "calibration/dataset.hpp"
#include "vision/detector.hpp"

namespace pickcell::calibration {

/// FNV-1a, 64 bit.
std::uint64_t fnv1a64(std::string_view bytes);

/// 16 lower-case hex digits.
std::string hexText(std::uint64_t value);

/// What a detection depends on besides the image.
struct DetectionKey {
  std::string target_hash;  ///< fnv1a64 of target.yaml, hex
  std::string detector;     ///< the detector options and the executable's stamp, as text
  bool operator==(const DetectionKey&) const = default;
};

/// The key for detecting `dataset`'s target with `options`. Throws pickcell::InputError if
/// target.yaml cannot be read.
DetectionKey detectionKey(const Dataset& dataset, const vision::DetectorOptions& options);

struct CachedImage {
  std::string image;  ///< as written in poses.csv (for people reading the file)
  std::string path;   ///< as opened
  std::uint64_t bytes = 0;
  std::uint64_t hash = 0;  ///< fnv1a64 of the file
  int width = 0;
  int height = 0;
  vision::Detection detection;
};

struct DetectionCache {
  DetectionKey key;
  std::vector<CachedImage> images;

  /// The entry for a file of this length and hash, or null.
  const CachedImage* find(std::uint64_t bytes, std::uint64_t hash) const;
};

/// The detections file that goes with a calibration file: its name with the extension replaced
/// by ".detections.json" (calibration.yaml: calibration.detections.json).
std::filesystem::path detectionCachePath(const std::filesystem::path& calibration_file);

/// Reads the file at `path` for `key`. Missing: an empty cache, no warning. Made under another key
/// (target or detector changed, or no target recorded): an empty cache and `note` says so
/// ("target.yaml changed since FILE was written: detecting afresh"). Corrupt: an empty cache and
/// `warning` says why. `point_count` is the target's, for checking the indices.
DetectionCache readDetectionCache(const std::filesystem::path& path, const DetectionKey& key,
                                  int point_count, std::string* note, std::string* warning);

/// The file's JSON text.
std::string detectionCacheJson(const DetectionCache& cache);

/// Writes the file atomically. Throws pickcell::InputError naming `path`.
void writeDetectionCache(const std::filesystem::path& path, const DetectionCache& cache);

}  // namespace pickcell::calibration
