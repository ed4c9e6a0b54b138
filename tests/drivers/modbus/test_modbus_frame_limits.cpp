// Quantities out of range against the real server thread on 127.0.0.1: a well-formed request
// (its length field and byte count agree) with too many registers is answered with exception 03
// and the connection stays; only a frame that cannot be delimited is closed.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "modbus/modbus_server.hpp"
#include "raw_socket.hpp"

namespace pickcell::drivers {
namespace {

namespace reg = cell::reg;
using Bytes = std::vector<std::uint8_t>;

// A PLC speaking raw Modbus/TCP: libmodbus refuses to build the requests these tests send.
using RawPlc = rawtcp::RawSocket;

void put16(Bytes& b, std::size_t value) {
  b.push_back(static_cast<std::uint8_t>(value >> 8));
  b.push_back(static_cast<std::uint8_t>(value));
}

// An FC16 of `count` registers from `address` whose byte count is 2 x count (one byte: at most
// 127 registers) and whose length field is `extra_length` more than the frame it heads.
Bytes fc16(std::uint16_t tid, std::uint16_t address, std::size_t count, int extra_length = 0) {
  Bytes b;
  put16(b, tid);
  put16(b, 0);
  put16(b, 7 + 2 * count + extra_length);
  b.push_back(1);     // unit
  b.push_back(0x10);  // FC16
  put16(b, address);
  put16(b, count);
  b.push_back(static_cast<std::uint8_t>(2 * count));
  for (std::size_t i = 0; i < count; ++i) put16(b, 0x0101);
  return b;
}

Bytes fc03(std::uint16_t tid, std::uint16_t address, std::uint16_t count) {
  Bytes b;
  put16(b, tid);
  put16(b, 0);
  put16(b, 6);
  b.push_back(1);
  b.push_back(0x03);
  put16(b, address);
  put16(b, count);
  return b;
}

// An exception reply: the transaction id echoed, function | 0x80, the code.
void expectException(const Bytes& reply, std::uint16_t tid, std::uint8_t function,
                     std::uint8_t code) {
  ASSERT_EQ(reply.size(), 9u);
  EXPECT_EQ(reply[0], tid >> 8);
  EXPECT_EQ(reply[1], tid & 0xFF);
  EXPECT_EQ(reply[5], 3);  // length: unit, function, code
  EXPECT_EQ(reply[7], function | 0x80);
  EXPECT_EQ(reply[8], code);
}

// The server counts a request after sending its reply: wait for the count.
template <typename Pred>
bool eventually(Pred pred) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (!pred() && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

class ModbusFrameLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ModbusServerConfig config;
    config.port = 0;
    server_ = std::make_unique<ModbusServer>(config, bank_);
    server_->start();
    port_ = server_->port();
    ASSERT_NE(port_, 0);
  }
  // The connection is still served: an FC03 of map_version is answered.
  void expectStillServed(const RawPlc& plc, std::uint16_t tid) {
    plc.send(fc03(tid, reg::kMapVersion, 1));
    const Bytes reply = plc.receive(11);
    ASSERT_EQ(reply.size(), 11u);
    EXPECT_EQ(reply[7], 0x03);
    EXPECT_EQ(reply[10], cell::kRegisterMapVersion);
  }
  cell::RegisterBank bank_;
  std::unique_ptr<ModbusServer> server_;
  std::uint16_t port_ = 0;
};

TEST_F(ModbusFrameLimitsTest, AnFc16OfMoreThan123RegistersGetsIllegalDataValue) {
  const auto before = bank_.snapshot();
  RawPlc plc(port_);
  for (std::size_t count : {124u, 125u, 127u}) {  // frames of 261 to 267 bytes
    SCOPED_TRACE("FC16 of " + std::to_string(count) + " registers");
    const auto tid = static_cast<std::uint16_t>(0x4100 + count);
    plc.send(fc16(tid, reg::kRequestBase, count));
    expectException(plc.receive(9), tid, 0x10, 3);
    expectStillServed(plc, 7);
  }
  // The largest allowed one still writes (here: past the request block, so exception 02).
  plc.send(fc16(9, reg::kRequestBase, 123));
  expectException(plc.receive(9), 9, 0x10, 2);
  EXPECT_EQ(bank_.snapshot(), before);
  EXPECT_EQ(server_->stats().dropped_bad_frame, 0u);
  EXPECT_TRUE(eventually([&] { return server_->stats().exceptions == 4u; }))
      << server_->stats().exceptions;
}

TEST_F(ModbusFrameLimitsTest, AnFc03OfMoreThan125RegistersGetsIllegalDataValue) {
  RawPlc plc(port_);
  for (std::uint16_t count : {126, 2000, 65535}) {
    SCOPED_TRACE("FC03 of " + std::to_string(count) + " registers");
    plc.send(fc03(count, 0, count));
    expectException(plc.receive(9), count, 0x03, 3);
  }
  expectStillServed(plc, 8);
  EXPECT_EQ(server_->stats().dropped_bad_frame, 0u);
}

// Longer than an ADU and not an FC16 whose byte count gives its length: it cannot be delimited
// with confidence, so the connection is closed, as for any malformed header.
TEST_F(ModbusFrameLimitsTest, AnOversizedFrameThatDisagreesWithItsByteCountIsClosed) {
  {
    RawPlc plc(port_);
    plc.send(fc16(1, reg::kRequestBase, 124, 1));  // one byte more than its byte count says
    plc.send({0});
    EXPECT_TRUE(plc.closedByServer());
  }
  {
    RawPlc plc(port_);
    plc.send(fc16(2, reg::kRequestBase, 127, 40));  // a length beyond any FC16
    EXPECT_TRUE(plc.closedByServer());
  }
  {
    RawPlc plc(port_);
    Bytes fc03_long = fc03(3, 0, 1);  // an FC03 of 261 bytes
    fc03_long[4] = 1;
    fc03_long[5] = 255;
    fc03_long.resize(261, 0);
    plc.send(fc03_long);
    EXPECT_TRUE(plc.closedByServer());
  }
  EXPECT_EQ(server_->stats().dropped_bad_frame, 3u);
  RawPlc good(port_);
  expectStillServed(good, 4);
}

}  // namespace
}  // namespace pickcell::drivers
