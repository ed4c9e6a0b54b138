// Reading the cycle records ring back (service/cycle_record_ring.hpp writes it): for
// `pickcell records` and `pickcell replay`, which read straight from the JSON files.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "io/json_write.hpp"

namespace pickcell::service {

struct RecordFile {
  std::uint64_t id = 0;
  io::Document doc;  ///< as stored in ID.json
};

/// A state directory (holding records/) or the records directory itself. Throws
/// pickcell::InputError naming `given` when it is neither.
std::filesystem::path recordsDirectory(const std::string& given);

/// The records in `dir`, oldest (lowest id) first. A damaged file does not hide the others: it is
/// left out and named in `skipped` ("PATH: not a JSON record object"). Throws pickcell::InputError
/// when the directory cannot be listed.
std::vector<RecordFile> readRecordFiles(const std::filesystem::path& dir,
                                        std::vector<std::string>& skipped);

/// A field as text: strings as they are, numbers and booleans printed; `fallback` when absent or
/// null.
std::string recordText(const io::Document& doc, const char* key, const std::string& fallback);

/// The file the record's `key` ("image", "overlay") names, when it still exists; empty otherwise.
std::filesystem::path recordImage(const std::filesystem::path& dir, const io::Document& doc,
                                  const char* key = "image");

}  // namespace pickcell::service
