#include "calibration/detection_cache.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include <nlohmann/json.hpp>

#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/json_write.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr const char* kFormat = "pickcell-detections-1";

std::string fileBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw InputError(path.string(), 0, "", "cannot be read");
  return text.str();
}

// The running executable's size and modification time: a rebuilt detector may find other points.
std::string executableStamp() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "unknown";
  const auto size = fs::file_size(self, ec);
  const auto time = fs::last_write_time(self, ec);
  if (ec) return "unknown";
  return std::to_string(size) + "@" + std::to_string(time.time_since_epoch().count());
}

std::uint64_t parseHex(const Json& value) {
  const std::string text = value.get<std::string>();
  if (text.size() != 16 || text.find_first_not_of("0123456789abcdef") != std::string::npos) {
    throw std::runtime_error("hash '" + text + "' is not 16 hex digits");
  }
  return std::stoull(text, nullptr, 16);
}

// One entry, checked: anything impossible makes the whole file untrusted.
CachedImage parseImage(const Json& j, int point_count) {
  CachedImage c;
  c.image = j.at("image").get<std::string>();
  c.path = j.at("path").get<std::string>();
  c.bytes = j.at("bytes").get<std::uint64_t>();
  c.hash = parseHex(j.at("fnv1a64"));
  c.width = j.at("width").get<int>();
  c.height = j.at("height").get<int>();
  if (c.width <= 0 || c.height <= 0) throw std::runtime_error(c.image + ": size is not positive");
  vision::Detection& d = c.detection;
  d.found = j.at("found").get<bool>();
  d.failure = j.at("failure").get<std::string>();
  d.search_level = j.at("search_level").get<int>();
  for (const Json& p : j.at("image_points")) {
    if (p.size() != 2) throw std::runtime_error(c.image + ": an image point is not [u, v]");
    const double u = p.at(0).get<double>();
    const double v = p.at(1).get<double>();
    if (!std::isfinite(u) || !std::isfinite(v) || u < -1 || v < -1 || u > c.width ||
        v > c.height) {
      throw std::runtime_error(c.image + ": an image point lies outside the image");
    }
    d.image_points.emplace_back(u, v);
  }
  for (const Json& k : j.at("object_indices")) {
    const int index = k.get<int>();
    if (index < 0 || index >= point_count) {
      throw std::runtime_error(c.image + ": object index " + std::to_string(index) +
                               " is not a point of the target");
    }
    d.object_indices.push_back(index);
  }
  if (d.image_points.size() != d.object_indices.size() || (d.found && d.image_points.empty())) {
    throw std::runtime_error(c.image + ": points and object indices do not pair up");
  }
  return c;
}

io::Document imageValue(const CachedImage& c) {
  io::Document points = io::Document::array();
  for (const auto& p : c.detection.image_points) points.push_back({p.x(), p.y()});
  io::Document indices = io::Document::array();
  for (int k : c.detection.object_indices) indices.push_back(k);
  return {{"image", c.image},
          {"path", c.path},
          {"bytes", c.bytes},
          {"fnv1a64", hexText(c.hash)},
          {"width", c.width},
          {"height", c.height},
          {"found", c.detection.found},
          {"failure", c.detection.failure},
          {"search_level", c.detection.search_level},
          {"image_points", std::move(points)},
          {"object_indices", std::move(indices)}};
}

// Why a file made under another key is set aside, for the note; empty when the key is the same.
// A file without target_hash is from before pickcell recorded it: made for another target, as
// far as anyone can tell.
std::string keyChange(const Json& doc, const DetectionKey& key, const fs::path& path) {
  const auto text = [&doc](const char* name) {
    const auto it = doc.find(name);
    return it != doc.end() && it->is_string() ? it->get<std::string>() : std::string();
  };
  const std::string stored_target = text("target_hash");
  if (stored_target.empty()) {
    return path.string() + " does not say which target.yaml it was made for (an older pickcell "
                           "wrote it): detecting afresh";
  }
  std::string what;
  if (stored_target != key.target_hash) {
    what = "target.yaml";
  } else if (text("detector") != key.detector) {
    what = "the detector (its settings or the pickcell build)";
  }
  return what.empty() ? what
                      : what + " changed since " + path.string() + " was written: detecting afresh";
}

}  // namespace

std::uint64_t fnv1a64(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;  // the offset basis
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;  // the 64-bit FNV prime
  }
  return h;
}

std::string hexText(std::uint64_t value) {
  char buffer[17];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(value));
  return buffer;
}

DetectionKey detectionKey(const Dataset& dataset, const vision::DetectorOptions& options) {
  DetectionKey key;
  key.target_hash = hexText(fnv1a64(fileBytes(dataset.directory / "target.yaml")));
  key.detector = "refinement " + std::to_string(static_cast<int>(options.refinement)) +
                 ", ambiguity_margin_deg " +
                 io::json_write::numberText(options.ambiguity_margin_deg) + ", pyramid_levels " +
                 std::to_string(options.pyramid_levels) + ", executable " + executableStamp();
  return key;
}

const CachedImage* DetectionCache::find(std::uint64_t bytes, std::uint64_t hash) const {
  for (const auto& c : images) {
    if (c.bytes == bytes && c.hash == hash) return &c;
  }
  return nullptr;
}

fs::path detectionCachePath(const fs::path& calibration_file) {
  fs::path p = calibration_file;
  p.replace_extension(".detections.json");
  return p;
}

DetectionCache readDetectionCache(const fs::path& path, const DetectionKey& key, int point_count,
                                  std::string* note, std::string* warning) {
  DetectionCache cache{key, {}};
  std::error_code ec;
  if (!fs::exists(path, ec)) return cache;
  try {
    const Json doc = Json::parse(fileBytes(path));
    if (doc.at("format").get<std::string>() != kFormat) {
      throw std::runtime_error("format is not " + std::string(kFormat));
    }
    // The key first: entries made for another target may name points this one does not have,
    // which is no damage.
    if (std::string changed = keyChange(doc, key, path); !changed.empty()) {
      if (note != nullptr) *note = std::move(changed);
      return cache;
    }
    std::vector<CachedImage> images;
    for (const Json& j : doc.at("images")) images.push_back(parseImage(j, point_count));
    cache.images = std::move(images);
  } catch (const std::exception& e) {
    if (warning != nullptr) {
      *warning = "ignoring " + path.string() + " (" + e.what() + "): detecting afresh";
    }
  }
  return cache;
}

std::string detectionCacheJson(const DetectionCache& cache) {
  io::Document images = io::Document::array();
  for (const auto& c : cache.images) images.push_back(imageValue(c));
  const io::Document doc = {{"format", kFormat},
                            {"target_hash", cache.key.target_hash},
                            {"detector", cache.key.detector},
                            {"images", std::move(images)}};
  return io::json_write::toJson(doc);
}

void writeDetectionCache(const fs::path& path, const DetectionCache& cache) {
  io::writeFileAtomically(path, detectionCacheJson(cache));
}

}  // namespace pickcell::calibration
