#include "cell/word_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

namespace pickcell::cell {
namespace {

TEST(WordCodec, Float32AbcdPutsHighWordFirst) {
  // 1.0f is 0x3F800000, -123.456f is 0xC2F6E979 (IEEE 754).
  EXPECT_EQ(encodeFloat32(1.0f, WordOrder::kAbcd), (Words{0x3F80, 0x0000}));
  EXPECT_EQ(encodeFloat32(-123.456f, WordOrder::kAbcd), (Words{0xC2F6, 0xE979}));
  EXPECT_EQ(encodeFloat32(-123.456f, WordOrder::kCdab), (Words{0xE979, 0xC2F6}));
  EXPECT_EQ(decodeFloat32(Words{0x4049, 0x0FDB}, WordOrder::kAbcd), 3.14159274f);
  EXPECT_EQ(decodeFloat32(Words{0x0FDB, 0x4049}, WordOrder::kCdab), 3.14159274f);
}

TEST(WordCodec, Float32RoundTripsBitExactInBothOrders) {
  const float values[] = {0.0f,
                          -0.0f,
                          1.0f,
                          -1.0f,
                          1234.5678f,
                          -987.654f,
                          1e-40f /*denormal*/,
                          std::numeric_limits<float>::max(),
                          -std::numeric_limits<float>::min(),
                          std::numeric_limits<float>::infinity()};
  for (auto order : {WordOrder::kAbcd, WordOrder::kCdab}) {
    for (float v : values) {
      const float back = decodeFloat32(encodeFloat32(v, order), order);
      std::uint32_t a = 0, b = 0;
      std::memcpy(&a, &v, 4);
      std::memcpy(&b, &back, 4);
      EXPECT_EQ(a, b) << v << " " << wordOrderName(order);
    }
  }
  EXPECT_TRUE(std::isnan(decodeFloat32(encodeFloat32(NAN, WordOrder::kCdab), WordOrder::kCdab)));
}

TEST(WordCodec, Int32TwosComplementInBothOrders) {
  EXPECT_EQ(encodeInt32(-1, WordOrder::kAbcd), (Words{0xFFFF, 0xFFFF}));
  EXPECT_EQ(encodeInt32(-2, WordOrder::kAbcd), (Words{0xFFFF, 0xFFFE}));
  EXPECT_EQ(encodeInt32(-2, WordOrder::kCdab), (Words{0xFFFE, 0xFFFF}));
  EXPECT_EQ(encodeInt32(0x12345678, WordOrder::kAbcd), (Words{0x1234, 0x5678}));
  EXPECT_EQ(encodeInt32(0x12345678, WordOrder::kCdab), (Words{0x5678, 0x1234}));
  for (std::int32_t v : {0, 1, -1, 65535, 65536, -65536, std::numeric_limits<std::int32_t>::min(),
                         std::numeric_limits<std::int32_t>::max()}) {
    for (auto order : {WordOrder::kAbcd, WordOrder::kCdab}) {
      EXPECT_EQ(decodeInt32(encodeInt32(v, order), order), v);
    }
  }
}

TEST(WordCodec, ScaledRoundsToNearestCountHalfAwayFromZero) {
  const auto counts = [](double v, double step) {
    const auto e = encodeReal(v, ValueEncoding::kScaledInt32, WordOrder::kAbcd, step);
    EXPECT_EQ(e.status, EncodeStatus::kOk) << v;
    return decodeInt32(e.words, WordOrder::kAbcd);
  };
  EXPECT_EQ(counts(123.4564, 0.001), 123456);
  EXPECT_EQ(counts(123.4566, 0.001), 123457);
  EXPECT_EQ(counts(-123.4566, 0.001), -123457);
  EXPECT_EQ(counts(-0.0004, 0.001), 0);
  // Exact ties with a binary step: away from zero, symmetric for negative values.
  EXPECT_EQ(counts(0.25, 0.5), 1);
  EXPECT_EQ(counts(-0.25, 0.5), -1);
  EXPECT_EQ(counts(0.75, 0.5), 2);
  // Metre conventions count micrometres.
  EXPECT_EQ(counts(-0.4567891, 1e-6), -456789);
}

TEST(WordCodec, ScaledRoundTripWithinHalfAStep) {
  for (auto order : {WordOrder::kAbcd, WordOrder::kCdab}) {
    for (double v : {0.0, 1.0, -1.0, 999.9994, -1500.1236, 179.9999, -180.0, 2147483.0}) {
      const auto e = encodeReal(v, ValueEncoding::kScaledInt32, order, 0.001);
      ASSERT_EQ(e.status, EncodeStatus::kOk);
      EXPECT_NEAR(decodeReal(e.words, ValueEncoding::kScaledInt32, order, 0.001), v, 0.0005 + 1e-9);
    }
  }
}

TEST(WordCodec, ScaledOutOfRangeSaturatesSymmetricallyAndReports) {
  constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();
  auto e = encodeReal(3e6, ValueEncoding::kScaledInt32, WordOrder::kCdab, 0.001);
  EXPECT_EQ(e.status, EncodeStatus::kOutOfRange);
  EXPECT_EQ(decodeInt32(e.words, WordOrder::kCdab), kMax);
  e = encodeReal(-3e6, ValueEncoding::kScaledInt32, WordOrder::kCdab, 0.001);
  EXPECT_EQ(e.status, EncodeStatus::kOutOfRange);
  EXPECT_EQ(decodeInt32(e.words, WordOrder::kCdab), -kMax);
  // The largest representable value is still fine.
  e = encodeReal(2147483.647, ValueEncoding::kScaledInt32, WordOrder::kAbcd, 0.001);
  EXPECT_EQ(e.status, EncodeStatus::kOk);
  EXPECT_EQ(decodeInt32(e.words, WordOrder::kAbcd), kMax);
  e = encodeReal(NAN, ValueEncoding::kScaledInt32, WordOrder::kAbcd, 0.001);
  EXPECT_EQ(e.status, EncodeStatus::kNotFinite);
  EXPECT_EQ(decodeInt32(e.words, WordOrder::kAbcd), 0);
}

TEST(WordCodec, Float32RangeAndNonFiniteAreReported) {
  auto e = encodeReal(1e39, ValueEncoding::kFloat32, WordOrder::kAbcd, 0);
  EXPECT_EQ(e.status, EncodeStatus::kOutOfRange);
  EXPECT_EQ(decodeFloat32(e.words, WordOrder::kAbcd), std::numeric_limits<float>::infinity());
  e = encodeReal(-1e39, ValueEncoding::kFloat32, WordOrder::kAbcd, 0);
  EXPECT_EQ(decodeFloat32(e.words, WordOrder::kAbcd), -std::numeric_limits<float>::infinity());
  e = encodeReal(std::numeric_limits<double>::quiet_NaN(), ValueEncoding::kFloat32,
                 WordOrder::kAbcd, 0);
  EXPECT_EQ(e.status, EncodeStatus::kNotFinite);
  // Rounding to float: 1234.56789 mm keeps ~0.0001 mm.
  e = encodeReal(1234.56789, ValueEncoding::kFloat32, WordOrder::kCdab, 0);
  EXPECT_EQ(e.status, EncodeStatus::kOk);
  EXPECT_NEAR(decodeReal(e.words, ValueEncoding::kFloat32, WordOrder::kCdab, 0), 1234.56789, 1e-4);
}

TEST(WordCodec, NamesParse) {
  EXPECT_EQ(parseWordOrder("abcd"), WordOrder::kAbcd);
  EXPECT_EQ(parseWordOrder("CDAB"), WordOrder::kCdab);
  EXPECT_FALSE(parseWordOrder("BADC"));
  EXPECT_EQ(parseValueEncoding("scaled_int32"), ValueEncoding::kScaledInt32);
  EXPECT_EQ(parseValueEncoding("FLOAT32"), ValueEncoding::kFloat32);
  EXPECT_FALSE(parseValueEncoding("int16"));
  EXPECT_EQ(wordOrderName(WordOrder::kCdab), "CDAB");
}

}  // namespace
}  // namespace pickcell::cell
