// The on-disk ring of cycle records, <state_directory>/records/:
//   00000042.json          one record per answered request (service/cycle_records.hpp)
//   00000042.png           the grabbed image, for failures and the last keep_successes successes
//   00000042.overlay.png   the same with what the cycle found drawn on it (vision/overlay.hpp)
// Ids count up from 1 and continue across restarts (the highest id found + 1). The ring holds at
// most max_count records and max_bytes of files (JSON and PNGs); the oldest records go first,
// before a new one is written, so the bounds hold at every moment. Beyond the last
// keep_successes successes with images, the older successes lose their PNGs and their JSON
// says so ("image": null). Each file is written atomically, the JSON last: a record exists once
// its JSON does, and an interrupted write leaves nothing that load() does not clean up.
//
// Used from one thread (the records worker); not thread-safe.
#pragma once

#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/json_write.hpp"

namespace pickcell::service {

struct RingLimits {
  std::size_t max_count = 1000;
  std::uint64_t max_bytes = 500ull << 20;
  std::size_t keep_successes = 20;
};

/// The file names of record `id` (8 digits, more once ids pass 99999999).
std::string recordJsonName(std::uint64_t id);
std::string recordImageName(std::uint64_t id);
std::string recordOverlayName(std::uint64_t id);
/// The id of a record's JSON file name ("00000042.json"), nullopt for any other name.
std::optional<std::uint64_t> recordJsonId(const std::string& file_name);

class RecordRing {
 public:
  /// Replaces a file atomically; throws pickcell::InputError when it cannot (a full disk).
  using WriteFile = std::function<void(const std::filesystem::path&, std::string_view)>;

  RecordRing(std::filesystem::path directory, RingLimits limits, WriteFile write);

  /// Creates the directory if needed and takes over the ring in it: ids, sizes, which records
  /// have images. Removes what an interrupted write left (temporary files, images without their
  /// record) and applies the limits. Throws pickcell::InputError when the directory cannot be
  /// created or listed; add() then tries again.
  void load();
  bool loaded() const { return loaded_; }

  /// Writes the next record and returns its id. `document` gets "id", "image" and "overlay"
  /// (file names, or null without images; keys it already has keep their place). Empty PNGs:
  /// no images. A record whose files alone exceed max_bytes is written without its images.
  /// Throws pickcell::InputError when a file cannot be written; nothing of the record stays.
  std::uint64_t add(io::Document document, bool success, const std::string& image_png,
                    const std::string& overlay_png);

  std::size_t count() const { return entries_.size(); }
  std::uint64_t bytes() const { return bytes_; }
  std::uint64_t nextId() const { return next_id_; }
  const std::filesystem::path& directory() const { return directory_; }

  /// What could not be cleaned up (files that would not go) since the last call, for the log.
  std::vector<std::string> takeProblems();

  /// The newest records that still have their images, for the status page.
  struct Recent {
    std::uint64_t last_image = 0;             ///< newest record with images; 0: none
    std::vector<std::uint64_t> last_failures;  ///< newest first, failures with images
  };
  Recent recent(std::size_t max_failures) const;

 private:
  struct Entry {
    std::uint64_t id = 0;
    std::uint64_t json_bytes = 0;
    std::uint64_t image_bytes = 0;  ///< both PNGs
    bool success = false;
    bool images = false;
  };

  void scan();
  void removeFile(const std::string& name);
  void removeOldest();
  /// Removes the PNGs of the oldest successes beyond keep_successes.
  void stripOldSuccesses();
  void stripImages(Entry& entry);
  /// Makes room for a record of `incoming` bytes.
  void makeRoom(std::uint64_t incoming);

  std::filesystem::path directory_;
  RingLimits limits_;
  WriteFile write_;
  bool loaded_ = false;
  std::deque<Entry> entries_;  // by id, oldest first
  std::uint64_t bytes_ = 0;
  std::uint64_t next_id_ = 1;
  std::vector<std::string> problems_;
};

}  // namespace pickcell::service
