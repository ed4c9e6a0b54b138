#include "service/cycle_record_ring.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <system_error>

#include "io/atomic_file.hpp"
#include "io/errors.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;

enum class Part { kJson, kImage, kOverlay };

struct Name {
  std::uint64_t id = 0;
  Part part = Part::kJson;
};

std::string idText(std::uint64_t id) {
  char text[32];
  std::snprintf(text, sizeof text, "%08llu", static_cast<unsigned long long>(id));
  return text;
}

// Only the names the ring writes itself; anything else in the directory is left alone.
std::optional<Name> parseName(const std::string& name) {
  std::uint64_t id = 0;
  const char* end = name.data() + name.size();
  const auto [rest, ec] = std::from_chars(name.data(), end, id);
  if (ec != std::errc() || rest == name.data()) return std::nullopt;
  const std::string_view suffix(rest, static_cast<std::size_t>(end - rest));
  std::optional<Name> out;
  if (suffix == ".json") out = Name{id, Part::kJson};
  if (suffix == ".png") out = Name{id, Part::kImage};
  if (suffix == ".overlay.png") out = Name{id, Part::kOverlay};
  if (out && idText(id) + std::string(suffix) != name) return std::nullopt;  // not canonical
  return out;
}

// A temporary file of an atomic write that never finished (io/atomic_file.hpp's naming).
bool isLeftTemporary(const std::string& name) {
  if (name.empty() || name[0] != '.') return false;
  const std::size_t tmp = name.rfind(".tmp-");
  return tmp != std::string::npos && parseName(name.substr(1, tmp - 1)).has_value();
}

std::optional<std::string> readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

io::Document parseRecord(const fs::path& path) {
  const auto text = readText(path);
  if (!text) return io::Document();
  io::Document doc = io::Document::parse(*text, nullptr, false);
  return doc.is_object() ? doc : io::Document();
}

bool isSuccess(const io::Document& doc) {
  const auto it = doc.find("result");
  return it != doc.end() && it->is_string() && it->get<std::string>() == "success";
}

std::uint64_t sizeOf(const fs::path& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  return ec ? 0 : size;
}

}  // namespace

std::string recordJsonName(std::uint64_t id) {
  return idText(id) + ".json";
}
std::string recordImageName(std::uint64_t id) {
  return idText(id) + ".png";
}
std::string recordOverlayName(std::uint64_t id) {
  return idText(id) + ".overlay.png";
}

std::optional<std::uint64_t> recordJsonId(const std::string& file_name) {
  const auto parsed = parseName(file_name);
  if (!parsed || parsed->part != Part::kJson) return std::nullopt;
  return parsed->id;
}

RecordRing::RecordRing(fs::path directory, RingLimits limits, WriteFile write)
    : directory_(std::move(directory)), limits_(limits), write_(std::move(write)) {
  if (!write_) write_ = io::writeFileAtomically;
  limits_.max_count = std::max<std::size_t>(limits_.max_count, 1);
}

void RecordRing::load() {
  io::createDirectoriesDurably(directory_);
  entries_.clear();
  bytes_ = 0;
  next_id_ = 1;
  scan();
  loaded_ = true;
  makeRoom(0);
  stripOldSuccesses();
}

void RecordRing::scan() {
  struct Found {
    bool json = false;
    std::uint64_t json_bytes = 0;
    std::uint64_t image_bytes = 0;
    bool images = false;
  };
  std::map<std::uint64_t, Found> found;
  std::error_code ec;
  for (const auto& item : fs::directory_iterator(directory_, ec)) {
    const std::string name = item.path().filename().string();
    if (isLeftTemporary(name)) {
      removeFile(name);
      continue;
    }
    const auto parsed = parseName(name);
    if (!parsed || !item.is_regular_file(ec)) continue;
    Found& f = found[parsed->id];
    const std::uint64_t size = sizeOf(item.path());
    if (parsed->part == Part::kJson) {
      f.json = true;
      f.json_bytes = size;
    } else {
      f.images = true;
      f.image_bytes += size;
    }
  }
  if (ec) {
    throw InputError(directory_.string(), 0, "", "cannot list the records: " + ec.message());
  }
  for (const auto& [id, f] : found) {
    next_id_ = std::max(next_id_, id + 1);
    if (!f.json) {
      // The images of a record whose JSON was never written: not a record.
      removeFile(recordImageName(id));
      removeFile(recordOverlayName(id));
      continue;
    }
    const bool success = isSuccess(parseRecord(directory_ / recordJsonName(id)));
    entries_.push_back({id, f.json_bytes, f.image_bytes, success, f.images});
    bytes_ += f.json_bytes + f.image_bytes;
  }
}

void RecordRing::removeFile(const std::string& name) {
  std::error_code ec;
  fs::remove(directory_ / name, ec);
  if (ec)
    problems_.push_back("cannot remove " + (directory_ / name).string() + ": " + ec.message());
}

void RecordRing::removeOldest() {
  const Entry& e = entries_.front();
  removeFile(recordImageName(e.id));
  removeFile(recordOverlayName(e.id));
  removeFile(recordJsonName(e.id));
  bytes_ -= e.json_bytes + e.image_bytes;
  entries_.pop_front();
}

void RecordRing::makeRoom(std::uint64_t incoming) {
  while (!entries_.empty() &&
         (entries_.size() > limits_.max_count || bytes_ + incoming > limits_.max_bytes ||
          (incoming > 0 && entries_.size() >= limits_.max_count))) {
    removeOldest();
  }
}

void RecordRing::stripImages(Entry& entry) {
  removeFile(recordImageName(entry.id));
  removeFile(recordOverlayName(entry.id));
  bytes_ -= entry.image_bytes;
  entry.image_bytes = 0;
  entry.images = false;
  // The record keeps saying what it is, without the files it no longer has.
  const fs::path json = directory_ / recordJsonName(entry.id);
  io::Document doc = parseRecord(json);
  if (doc.is_null()) return;
  doc["image"] = nullptr;
  doc["overlay"] = nullptr;
  const std::string text = io::json_write::toJson(doc);
  try {
    write_(json, text);
    bytes_ = bytes_ - entry.json_bytes + text.size();
    entry.json_bytes = text.size();
  } catch (const InputError& e) {
    problems_.push_back(e.what());
  }
}

void RecordRing::stripOldSuccesses() {
  std::size_t kept = 0;
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it) {
    if (!it->success || !it->images) continue;
    if (++kept > limits_.keep_successes) stripImages(*it);
  }
}

RecordRing::Recent RecordRing::recent(std::size_t max_failures) const {
  Recent recent;
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it) {
    if (!it->images) continue;
    if (recent.last_image == 0) recent.last_image = it->id;
    if (!it->success && recent.last_failures.size() < max_failures) {
      recent.last_failures.push_back(it->id);
    }
    if (recent.last_failures.size() >= max_failures) break;
  }
  return recent;
}

std::uint64_t RecordRing::add(io::Document document, bool success, const std::string& image_png,
                              const std::string& overlay_png) {
  if (!loaded_) load();
  const std::uint64_t id = next_id_;
  bool images = !image_png.empty() || !overlay_png.empty();
  std::string json;
  const auto render = [&] {
    document["id"] = id;
    document["image"] = images && !image_png.empty() ? io::Document(recordImageName(id)) : nullptr;
    document["overlay"] =
        images && !overlay_png.empty() ? io::Document(recordOverlayName(id)) : nullptr;
    json = io::json_write::toJson(document);
  };
  render();
  std::uint64_t image_bytes = image_png.size() + overlay_png.size();
  if (images && json.size() + image_bytes > limits_.max_bytes) {
    images = false;  // alone over the bound: the record without its pictures
    image_bytes = 0;
    render();
  }
  makeRoom(json.size() + image_bytes);
  std::vector<std::string> written;
  try {
    for (const auto& [name, bytes] : {std::pair{recordImageName(id), &image_png},
                                      std::pair{recordOverlayName(id), &overlay_png}}) {
      if (!images || bytes->empty()) continue;
      write_(directory_ / name, *bytes);
      written.push_back(name);
    }
    write_(directory_ / recordJsonName(id), json);
  } catch (...) {
    for (const std::string& name : written) removeFile(name);
    throw;
  }
  entries_.push_back({id, json.size(), image_bytes, success, images});
  bytes_ += json.size() + image_bytes;
  ++next_id_;
  if (success && images) stripOldSuccesses();
  return id;
}

std::vector<std::string> RecordRing::takeProblems() {
  std::vector<std::string> out;
  out.swap(problems_);
  return out;
}

}  // namespace pickcell::service
