#include "cell/word_codec.hpp"

#include <bit>
#include <cmath>
#include <limits>

namespace pickcell::cell {
namespace {

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto lower = [](char c) {
      return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
    };
    if (lower(a[i]) != lower(b[i])) return false;
  }
  return true;
}

}  // namespace

std::string_view wordOrderName(WordOrder order) {
  return order == WordOrder::kAbcd ? "ABCD" : "CDAB";
}

std::optional<WordOrder> parseWordOrder(std::string_view name) {
  if (equalsIgnoreCase(name, "ABCD")) return WordOrder::kAbcd;
  if (equalsIgnoreCase(name, "CDAB")) return WordOrder::kCdab;
  return std::nullopt;
}

std::string_view valueEncodingName(ValueEncoding encoding) {
  return encoding == ValueEncoding::kFloat32 ? "float32" : "scaled_int32";
}

std::optional<ValueEncoding> parseValueEncoding(std::string_view name) {
  if (equalsIgnoreCase(name, "float32")) return ValueEncoding::kFloat32;
  if (equalsIgnoreCase(name, "scaled_int32")) return ValueEncoding::kScaledInt32;
  return std::nullopt;
}

Words splitWords(std::uint32_t bits, WordOrder order) {
  const auto high = static_cast<std::uint16_t>(bits >> 16);
  const auto low = static_cast<std::uint16_t>(bits & 0xFFFFu);
  return order == WordOrder::kAbcd ? Words{high, low} : Words{low, high};
}

std::uint32_t joinWords(Words words, WordOrder order) {
  const std::uint32_t high = order == WordOrder::kAbcd ? words[0] : words[1];
  const std::uint32_t low = order == WordOrder::kAbcd ? words[1] : words[0];
  return (high << 16) | low;
}

Words encodeFloat32(float value, WordOrder order) {
  return splitWords(std::bit_cast<std::uint32_t>(value), order);
}

float decodeFloat32(Words words, WordOrder order) {
  return std::bit_cast<float>(joinWords(words, order));
}

Words encodeInt32(std::int32_t value, WordOrder order) {
  return splitWords(static_cast<std::uint32_t>(value), order);
}

std::int32_t decodeInt32(Words words, WordOrder order) {
  return static_cast<std::int32_t>(joinWords(words, order));
}

EncodedValue encodeReal(double value, ValueEncoding encoding, WordOrder order, double step) {
  EncodedValue out;
  if (encoding == ValueEncoding::kFloat32) {
    if (!std::isfinite(value)) out.status = EncodeStatus::kNotFinite;
    if (std::isfinite(value) && std::abs(value) > std::numeric_limits<float>::max()) {
      out.status = EncodeStatus::kOutOfRange;
      value = std::copysign(std::numeric_limits<double>::infinity(), value);
    }
    out.words = encodeFloat32(static_cast<float>(value), order);
    return out;
  }
  if (!std::isfinite(value)) {
    out.status = EncodeStatus::kNotFinite;
    out.words = encodeInt32(0, order);
    return out;
  }
  constexpr double kMax = std::numeric_limits<std::int32_t>::max();
  double counts = std::round(value / step);  // half away from zero
  if (std::abs(counts) > kMax) {
    out.status = EncodeStatus::kOutOfRange;
    counts = std::copysign(kMax, counts);
  }
  out.words = encodeInt32(static_cast<std::int32_t>(counts), order);
  return out;
}

double decodeReal(Words words, ValueEncoding encoding, WordOrder order, double step) {
  if (encoding == ValueEncoding::kFloat32) return decodeFloat32(words, order);
  return static_cast<double>(decodeInt32(words, order)) * step;
}

}  // namespace pickcell::cell
