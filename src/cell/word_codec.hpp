// 32-bit values in pairs of 16-bit Modbus holding registers.
//
// Modbus registers are 16-bit big-endian words; a 32-bit value needs two of them and PLC vendors
// disagree on which comes first. Bytes A B C D are the value's big-endian bytes (A most
// significant): ABCD puts the high word in the lower register address (Modicon/Schneider, most
// "big-endian" PLCs), CDAB the low word first (Siemens "word swap", many Rockwell setups).
//
// We encode with our own code instead of libmodbus' modbus_set_float_*: in Debian 12's libmodbus
// 3.1.6 those helpers swap the bytes inside each word (set_float_abcd(1.0f) gives 0x803F 0x0000,
// not 0x3F80 0x0000) and the getters do not invert the setters, so set-then-get does not round
// trip. tests/drivers/test_libmodbus_float.cpp checks that claim on the installed library.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace pickcell::cell {

enum class WordOrder : std::uint8_t {
  kAbcd = 0,  ///< high word first (lower address)
  kCdab = 1,  ///< low word first
};

/// How a 32-bit register pair carries a real number.
enum class ValueEncoding : std::uint8_t {
  kFloat32 = 0,      ///< IEEE 754 single precision
  kScaledInt32 = 1,  ///< two's complement int32 counting a fixed step (see scaledStep in the map)
};

using Words = std::array<std::uint16_t, 2>;

std::string_view wordOrderName(WordOrder order);                 // "ABCD" / "CDAB"
std::optional<WordOrder> parseWordOrder(std::string_view name);  // case-insensitive
std::string_view valueEncodingName(ValueEncoding encoding);      // "float32" / "scaled_int32"
std::optional<ValueEncoding> parseValueEncoding(std::string_view name);

/// Raw 32 bits <-> two registers in the given word order.
Words splitWords(std::uint32_t bits, WordOrder order);
std::uint32_t joinWords(Words words, WordOrder order);

Words encodeFloat32(float value, WordOrder order);
float decodeFloat32(Words words, WordOrder order);

Words encodeInt32(std::int32_t value, WordOrder order);
std::int32_t decodeInt32(Words words, WordOrder order);

/// Why a real value was not represented exactly-as-rounded.
enum class EncodeStatus : std::uint8_t {
  kOk = 0,
  kOutOfRange,  ///< magnitude beyond the format; the words hold the saturated value
  kNotFinite,   ///< NaN or infinity; the words hold 0 (scaled) or the IEEE NaN/inf (float)
};

struct EncodedValue {
  Words words{};
  EncodeStatus status = EncodeStatus::kOk;
};

/// A real value (in the register's unit) to two registers.
/// float32: rounded to nearest float; beyond +-FLT_MAX it becomes +-inf and reports kOutOfRange.
/// scaled_int32: count = round-half-away-from-zero(value / step); beyond +-(2^31 - 1) counts it
/// saturates at +-(2^31 - 1) and reports kOutOfRange (-2^31 is never produced, so the range is
/// symmetric). A non-finite value gives count 0 and kNotFinite.
EncodedValue encodeReal(double value, ValueEncoding encoding, WordOrder order, double step);
/// Two registers to a real value; float32 ignores `step`. May return NaN/inf for float32 input.
double decodeReal(Words words, ValueEncoding encoding, WordOrder order, double step);

}  // namespace pickcell::cell
