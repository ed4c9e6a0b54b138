// Checks, on the installed libmodbus, the claim that made us write our own 32-bit codec
// (src/cell/word_codec.hpp): Debian 12's libmodbus 3.1.6 modbus_set_float_abcd/cdab produce
// byte-swapped words and modbus_get_float_* do not invert them.
#include <gtest/gtest.h>
#include <modbus.h>

#include "cell/word_codec.hpp"

namespace pickcell::cell {
namespace {

TEST(LibmodbusFloat, Version316HelpersDoNotRoundTrip) {
  if (!(LIBMODBUS_VERSION_MAJOR == 3 && LIBMODBUS_VERSION_MINOR == 1 &&
        LIBMODBUS_VERSION_MICRO == 6)) {
    GTEST_SKIP() << "finding recorded for libmodbus 3.1.6 only; this is "
                 << LIBMODBUS_VERSION_STRING;
  }
  const float values[] = {1.0f, -123.456f, 3.14159274f, 1e6f};
  int broken = 0;
  for (float v : values) {
    std::uint16_t lib[2] = {0, 0};
    modbus_set_float_abcd(v, lib);
    const Words ours = encodeFloat32(v, WordOrder::kAbcd);
    // Ours is IEEE big-endian high word first; libmodbus 3.1.6 swaps the bytes of each word.
    EXPECT_EQ(lib[0], static_cast<std::uint16_t>((ours[0] >> 8) | (ours[0] << 8))) << v;
    if (modbus_get_float_abcd(lib) != v) ++broken;
    modbus_set_float_cdab(v, lib);
    if (modbus_get_float_cdab(lib) != v) ++broken;
  }
  // Every value fails to round trip in both orders: the helpers are unusable.
  EXPECT_EQ(broken, 8);
  // Our codec agrees with the unsuffixed (deprecated) modbus_set_float, which is plain CDAB.
  std::uint16_t lib[2] = {0, 0};
  modbus_set_float(-123.456f, lib);
  EXPECT_EQ((Words{lib[0], lib[1]}), encodeFloat32(-123.456f, WordOrder::kCdab));
}

}  // namespace
}  // namespace pickcell::cell
