// The `modbus:` keys that shape the register map. They are read here once, for the daemon's
// configuration and for `pickcell registers --config`, so the two can never disagree.
#include <string>

#include "cell/register_map.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::cell {

RegisterMapOptions parseRegisterMapOptions(const io::yaml_read::MapReader& modbus) {
  RegisterMapOptions o;
  if (auto text = modbus.optionalText("float_word_order")) {
    const auto order = parseWordOrder(*text);
    if (!order) modbus.fail("float_word_order", "is '" + *text + "', expected ABCD or CDAB");
    o.word_order = *order;
  }
  if (auto text = modbus.optionalText("value_encoding")) {
    const auto encoding = parseValueEncoding(*text);
    if (!encoding) {
      modbus.fail("value_encoding", "is '" + *text + "', expected float32 or scaled_int32");
    }
    o.encoding = *encoding;
  }
  if (auto text = modbus.optionalText("pose_convention")) {
    const auto convention = geometry::parsePoseConvention(*text);
    if (!convention || geometry::columnNames(*convention).size() != 6) {
      modbus.fail("pose_convention", "is '" + *text +
                                         "', expected a 6-value convention: xyz_mm_rpy_deg, "
                                         "xyz_m_rotvec_rad or xyz_m_thetau");
    }
    o.pose_convention = *convention;
  }
  const int period = modbus.optionalInteger("heartbeat_period_ms").value_or(o.heartbeat_period_ms);
  if (period < 1 || period > 65535) {
    modbus.fail("heartbeat_period_ms",
                "is " + std::to_string(period) + ", expected 1..65535 (milliseconds)");
  }
  o.heartbeat_period_ms = static_cast<std::uint16_t>(period);
  return o;
}

}  // namespace pickcell::cell
