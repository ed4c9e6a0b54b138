// `records:` in pickcelld.yaml: the bounds of the cycle records ring (cycle_records.hpp). Apart
// from cycle_records.hpp so that daemon_config.hpp can hold it without the worker's includes.
#pragma once

#include <string>

namespace YAML {
class Node;
}

namespace pickcell::service {

struct RecordsConfig {
  bool enabled = true;      ///< false: nothing is recorded
  int max_count = 1000;     ///< 1..1000000 records in the ring
  double max_mb = 500;      ///< > 0 (MiB, 2^20 bytes): records and images together
  int keep_successes = 20;  ///< 0..max_count: the last this many successes keep their images
};

/// Reads a `records:` mapping; `prefix` is its key path ("records") for messages. Throws
/// pickcell::InputError naming the file, line and key (unknown keys, wrong types, ranges).
RecordsConfig parseRecordsConfig(const YAML::Node& node, const std::string& file,
                                 const std::string& prefix);

}  // namespace pickcell::service
