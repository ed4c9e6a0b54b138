// drivers::ModbusClient against the real drivers::ModbusServer (and a silent socket) on
// 127.0.0.1 with ephemeral ports.
#include "modbus/modbus_client.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <memory>

#include "cell/register_bank.hpp"
#include "modbus/modbus_server.hpp"

namespace pickcell::drivers {
namespace {

namespace reg = cell::reg;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kIllegalDataAddress = 2;

class ModbusClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ModbusServerConfig config;
    config.port = 0;  // a free ephemeral port
    server_ = std::make_unique<ModbusServer>(config, bank_);
    server_->start();
    ASSERT_NE(server_->port(), 0);
  }
  ModbusClient client(milliseconds timeout = milliseconds(1000)) const {
    return ModbusClient({"127.0.0.1", server_->port(), timeout});
  }

  cell::RegisterBank bank_;
  std::unique_ptr<ModbusServer> server_;
};

TEST_F(ModbusClientTest, ReadsAndWritesHoldingRegisters) {
  bank_.publishState(cell::CellState::kReady);
  ModbusClient c = client();
  ASSERT_TRUE(c.connect()) << c.lastError();
  EXPECT_TRUE(c.connected());
  const auto status = c.readHoldingRegisters(reg::kStatusBase, reg::kStatusEnd);
  ASSERT_TRUE(status) << c.lastError();
  ASSERT_EQ(status->size(), static_cast<std::size_t>(reg::kStatusEnd));
  EXPECT_EQ((*status)[reg::kMapVersion], cell::kRegisterMapVersion);
  EXPECT_EQ((*status)[reg::kState], 1);

  // A whole request in one FC16: command, job, robot_x, the rest zero, request_id last.
  std::vector<std::uint16_t> words(reg::kRequestEnd - reg::kCommand, 0);
  words[0] = static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
  words[1] = 4;
  const cell::Words x = cell::encodeFloat32(412.5F, cell::WordOrder::kAbcd);
  words[2] = x[0];
  words[3] = x[1];
  words.back() = 7;
  ASSERT_TRUE(c.writeRegisters(reg::kCommand, words)) << c.lastError();
  const cell::PlcRequest request = bank_.readRequest();
  EXPECT_EQ(request.generation, 1u);
  EXPECT_EQ(request.request_id, 7);
  EXPECT_EQ(request.job, 4);
  EXPECT_FLOAT_EQ(static_cast<float>(request.robot_values[0]), 412.5F);
  const auto back = c.readHoldingRegisters(reg::kCommand, reg::kRequestEnd - reg::kCommand);
  ASSERT_TRUE(back);
  EXPECT_EQ(*back, words);
  EXPECT_EQ(c.lastError(), "");
}

TEST_F(ModbusClientTest, AnExceptionAnswerIsReportedAndKeepsTheLink) {
  ModbusClient c = client();
  ASSERT_TRUE(c.connect());
  EXPECT_FALSE(c.readHoldingRegisters(reg::kStatusEnd, 1));  // the gap after the status block
  EXPECT_EQ(c.lastException(), kIllegalDataAddress);
  EXPECT_NE(c.lastError().find("read of 1 registers at 9"), std::string::npos) << c.lastError();
  EXPECT_TRUE(c.connected());
  const std::vector<std::uint16_t> one = {3};
  EXPECT_FALSE(c.writeRegisters(reg::kState, one));  // read-only
  EXPECT_EQ(c.lastException(), kIllegalDataAddress);
  // The link still works.
  EXPECT_TRUE(c.readHoldingRegisters(reg::kMapVersion, 1));
  EXPECT_TRUE(c.connected());
}

TEST_F(ModbusClientTest, CountsBeyondTheProtocolAreRefusedWithoutSending) {
  ModbusClient c = client();
  ASSERT_TRUE(c.connect());
  EXPECT_FALSE(c.readHoldingRegisters(0, 0));
  EXPECT_FALSE(c.readHoldingRegisters(0, 126));
  EXPECT_EQ(c.lastException(), 0);
  EXPECT_NE(c.lastError().find("1..125"), std::string::npos) << c.lastError();
  EXPECT_FALSE(c.writeRegisters(reg::kCommand, std::vector<std::uint16_t>(124, 0)));
  EXPECT_FALSE(c.writeRegisters(reg::kCommand, {}));
  EXPECT_TRUE(c.connected());
  EXPECT_EQ(server_->stats().requests, 0u);
}

TEST_F(ModbusClientTest, ConnectFailsWithTheReasonWhenNobodyListens) {
  const std::uint16_t port = server_->port();
  server_.reset();
  ModbusClient c({"127.0.0.1", port, milliseconds(500)});
  EXPECT_FALSE(c.connect());
  EXPECT_FALSE(c.connected());
  EXPECT_NE(c.lastError().find("cannot connect to 127.0.0.1:" + std::to_string(port)),
            std::string::npos)
      << c.lastError();
  EXPECT_FALSE(c.readHoldingRegisters(0, 1));
  EXPECT_NE(c.lastError().find("not connected"), std::string::npos) << c.lastError();
}

TEST_F(ModbusClientTest, ALostServerClosesTheLinkAndConnectOpensItAgain) {
  ModbusClient c = client();
  ASSERT_TRUE(c.connect());
  ASSERT_TRUE(c.readHoldingRegisters(0, 1));
  server_->stop();
  EXPECT_FALSE(c.readHoldingRegisters(0, 1));
  EXPECT_EQ(c.lastException(), 0);
  EXPECT_FALSE(c.connected());
  EXPECT_FALSE(c.connect());  // nobody listens any more

  ModbusServerConfig config;
  config.port = 0;
  server_ = std::make_unique<ModbusServer>(config, bank_);
  server_->start();
  ModbusClient again = client();
  ASSERT_TRUE(again.connect());
  EXPECT_TRUE(again.readHoldingRegisters(0, 1));
}

TEST(ModbusClient, ASilentServerTimesOutAfterTheResponseTimeout) {
  // A socket that accepts (the kernel does, from the backlog) and never answers.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ModbusClient c({"127.0.0.1", ntohs(addr.sin_port), milliseconds(200)});
  ASSERT_TRUE(c.connect()) << c.lastError();
  const auto start = Clock::now();
  EXPECT_FALSE(c.readHoldingRegisters(0, 1));
  const auto waited = std::chrono::duration_cast<milliseconds>(Clock::now() - start);
  EXPECT_GE(waited.count(), 150);
  EXPECT_LT(waited.count(), 1500);
  EXPECT_EQ(c.lastException(), 0);
  EXPECT_NE(c.lastError().find("timed out"), std::string::npos) << c.lastError();
  // Closed, so that a late answer can never be read as the next request's.
  EXPECT_FALSE(c.connected());
  ::close(fd);
}

TEST(ModbusClient, RefusesAHostThatIsNotAnAddressAndAZeroTimeout) {
  EXPECT_THROW(ModbusClient({"plc.local", 502, milliseconds(1000)}), ModbusClientError);
  EXPECT_THROW(ModbusClient({"127.0.0.1", 502, milliseconds(0)}), ModbusClientError);
  EXPECT_NO_THROW(ModbusClient({"10.0.0.5", 502, milliseconds(1)}));
}

}  // namespace
}  // namespace pickcell::drivers
