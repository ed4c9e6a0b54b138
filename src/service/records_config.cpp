#include "service/records_config.hpp"

#include <yaml-cpp/yaml.h>

#include "io/yaml_read.hpp"

namespace pickcell::service {
namespace {

constexpr int kMaxCount = 1000000;
constexpr double kMaxMb = 1e6;

}  // namespace

RecordsConfig parseRecordsConfig(const YAML::Node& node, const std::string& file,
                                 const std::string& prefix) {
  const io::yaml_read::MapReader map(node, file, prefix);
  map.allowOnly({"enabled", "max_count", "max_mb", "keep_successes"});
  RecordsConfig c;
  c.enabled = map.optionalFlag("enabled").value_or(c.enabled);
  c.max_count = map.optionalInteger("max_count").value_or(c.max_count);
  if (c.max_count < 1 || c.max_count > kMaxCount) {
    map.fail("max_count", "is " + std::to_string(c.max_count) + ", expected 1.." +
                              std::to_string(kMaxCount) + " records");
  }
  c.max_mb = map.optionalNumber("max_mb").value_or(c.max_mb);
  if (!(c.max_mb > 0) || c.max_mb > kMaxMb) {
    map.fail("max_mb", "is " + io::yaml_read::numberText(c.max_mb) +
                           ", expected > 0 and <= 1000000 (MiB of records and images)");
  }
  // At most max_count: more successes with images than records cannot be kept.
  c.keep_successes = map.optionalInteger("keep_successes").value_or(c.keep_successes);
  if (c.keep_successes < 0 || c.keep_successes > c.max_count) {
    map.fail("keep_successes", "is " + std::to_string(c.keep_successes) + ", expected 0.." +
                                   std::to_string(c.max_count) + " (at most max_count)");
  }
  return c;
}

}  // namespace pickcell::service
