// The real server thread against real libmodbus clients and raw sockets on 127.0.0.1.
#include "modbus/modbus_server.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <iostream>
#include <memory>
#include <thread>
#include <vector>

#include "raw_socket.hpp"

namespace pickcell::drivers {
namespace {

using cell::ModbusException;
using cell::RegisterBank;
namespace reg = cell::reg;
using Clock = std::chrono::steady_clock;
using rawtcp::RawSocket;
using std::chrono::milliseconds;

struct ModbusFree {
  void operator()(modbus_t* ctx) const {
    modbus_close(ctx);
    modbus_free(ctx);
  }
};
using ClientPtr = std::unique_ptr<modbus_t, ModbusFree>;

ClientPtr connectClient(std::uint16_t port) {
  ClientPtr ctx(modbus_new_tcp("127.0.0.1", port));
  EXPECT_TRUE(ctx);
  if (!ctx) return ctx;
  modbus_set_response_timeout(ctx.get(), 1, 0);
  EXPECT_EQ(modbus_connect(ctx.get()), 0) << modbus_strerror(errno);
  return ctx;
}

int readOne(modbus_t* ctx, int address) {
  std::uint16_t v = 0;
  if (modbus_read_registers(ctx, address, 1, &v) != 1) return -1;
  return v;
}

std::vector<std::uint8_t> fc03Frame(std::uint16_t tid, std::uint16_t address, std::uint16_t n) {
  return {static_cast<std::uint8_t>(tid >> 8),
          static_cast<std::uint8_t>(tid),
          0,
          0,
          0,
          6,
          1,
          3,
          static_cast<std::uint8_t>(address >> 8),
          static_cast<std::uint8_t>(address),
          static_cast<std::uint8_t>(n >> 8),
          static_cast<std::uint8_t>(n)};
}

template <typename Pred>
bool eventually(Pred pred, milliseconds timeout = milliseconds(2000)) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(milliseconds(5));
  }
  return pred();
}

ModbusServerConfig testConfig() {
  ModbusServerConfig config;
  config.port = 0;  // a free ephemeral port
  return config;
}

class ModbusServerTest : public ::testing::Test {
 protected:
  void startServer(const ModbusServerConfig& config = testConfig()) {
    server_ = std::make_unique<ModbusServer>(config, bank_);
    server_->start();
    port_ = server_->port();
    ASSERT_NE(port_, 0);
  }
  RegisterBank bank_;
  std::unique_ptr<ModbusServer> server_;
  std::uint16_t port_ = 0;
};

TEST_F(ModbusServerTest, ReadsAndWritesHoldingRegisters) {
  startServer();
  bank_.publishState(cell::CellState::kReady);
  auto c = connectClient(port_);
  std::uint16_t status[reg::kStatusEnd] = {};
  ASSERT_EQ(modbus_read_registers(c.get(), 0, reg::kStatusEnd, status), reg::kStatusEnd);
  EXPECT_EQ(status[reg::kMapVersion], cell::kRegisterMapVersion);
  EXPECT_EQ(status[reg::kState], 1);
  // FC06
  ASSERT_EQ(modbus_write_register(c.get(), reg::kJob, 17), 1);
  EXPECT_EQ(readOne(c.get(), reg::kJob), 17);
  // FC16: parameters, then the request id in a second write.
  std::uint16_t params[14] = {1, 5};
  const auto x = cell::encodeFloat32(412.5f, cell::WordOrder::kAbcd);
  params[2] = x[0];
  params[3] = x[1];
  ASSERT_EQ(modbus_write_registers(c.get(), reg::kCommand, 14, params), 14);
  EXPECT_EQ(bank_.requestGeneration(), 0u);
  ASSERT_EQ(modbus_write_register(c.get(), reg::kRequestId, 1), 1);
  const auto request = bank_.readRequest();
  EXPECT_EQ(request.generation, 1u);
  EXPECT_EQ(request.command, 1);
  EXPECT_EQ(request.job, 5);
  EXPECT_FLOAT_EQ(static_cast<float>(request.robot_values[0]), 412.5f);
}

TEST_F(ModbusServerTest, ForbiddenAccessGetsExceptionsAndChangesNothing) {
  startServer();
  auto c = connectClient(port_);
  ASSERT_EQ(modbus_write_register(c.get(), reg::kJob, 3), 1);
  const auto before = bank_.snapshot();
  errno = 0;
  EXPECT_EQ(modbus_write_register(c.get(), reg::kState, 1), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c.get(), reg::kResponseId, 0), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // FC16 spanning read-only result registers, the gap and the writable request block.
  std::vector<std::uint16_t> span(reg::kJob + 1 - reg::kSetpoint, 0x7777);
  EXPECT_EQ(
      modbus_write_registers(c.get(), reg::kSetpoint, static_cast<int>(span.size()), span.data()),
      -1);
  EXPECT_EQ(errno, EMBXILADD);
  // FC16 starting writable, running past the end of the map.
  std::vector<std::uint16_t> tail(reg::kRequestEnd - reg::kJob + 1, 0x7777);
  EXPECT_EQ(modbus_write_registers(c.get(), reg::kJob, static_cast<int>(tail.size()), tail.data()),
            -1);
  EXPECT_EQ(errno, EMBXILADD);
  std::uint16_t out[4];
  EXPECT_EQ(modbus_read_registers(c.get(), reg::kStatusEnd, 1, out), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_registers(c.get(), 60000, 4, out), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_input_registers(c.get(), 0, 1, out), -1);  // FC04: not served
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(bank_.snapshot(), before);
  // The connection survives exceptions.
  EXPECT_EQ(readOne(c.get(), reg::kJob), 3);
  EXPECT_GE(server_->stats().exceptions, 7u);
}

TEST_F(ModbusServerTest, MalformedPduLengthGetsIllegalDataValue) {
  startServer();
  RawSocket raw(port_);
  // FC03 with quantity 0, then an FC16 whose byte count disagrees with its quantity.
  raw.send(fc03Frame(7, 0, 0));
  auto reply = raw.receive(9);
  ASSERT_EQ(reply.size(), 9u);
  EXPECT_EQ(reply[7], 0x83);
  EXPECT_EQ(reply[8], 3);
  raw.send({0, 8, 0, 0, 0, 9, 1, 0x10, 0, 200, 0, 2, 2, 0, 1});
  reply = raw.receive(9);
  ASSERT_EQ(reply.size(), 9u);
  EXPECT_EQ(reply[0], 0);
  EXPECT_EQ(reply[1], 8);  // transaction id echoed
  EXPECT_EQ(reply[7], 0x90);
  EXPECT_EQ(reply[8], 3);
  EXPECT_EQ(bank_.readRequest().command, 0);
}

TEST_F(ModbusServerTest, HandshakeEndToEnd) {
  startServer();
  bank_.publishState(cell::CellState::kReady);
  std::atomic<bool> stop{false};
  std::thread cycle([&] {
    std::uint64_t seen = 0;
    while (!stop) {
      const auto request = bank_.waitForRequest(seen, milliseconds(20));
      if (!request) continue;
      seen = request->generation;
      if (!bank_.beginRequest(*request)) continue;
      std::this_thread::sleep_for(milliseconds(30));  // "image processing"
      cell::CycleResult r;
      r.response_id = request->request_id;
      r.generation = request->generation;
      r.code = cell::ResultCode::kSuccess;
      r.command = request->command;
      r.job = request->job;
      r.base_T_flange = *request->base_T_flange;
      r.base_T_flange.translation().z() -= 50.0;  // "go 50 mm down"
      r.cycle_time_ms = 30;
      bank_.publishResult(r);
    }
  });
  auto plc = connectClient(port_);
  for (std::uint16_t id = 1; id <= 3; ++id) {
    const float pose[6] = {400.0f + id, -100.0f, 300.0f, 180.0f, 0.0f, 90.0f};
    std::uint16_t block[14] = {1, static_cast<std::uint16_t>(10 + id)};
    for (int i = 0; i < 6; ++i) {
      const auto w = cell::encodeFloat32(pose[i], cell::WordOrder::kAbcd);
      block[2 + 2 * i] = w[0];
      block[3 + 2 * i] = w[1];
    }
    ASSERT_EQ(modbus_write_registers(plc.get(), reg::kCommand, 14, block), 14);
    ASSERT_EQ(modbus_write_register(plc.get(), reg::kRequestId, id), 1);
    std::uint16_t result[reg::kResultEnd - reg::kResultBase] = {};
    ASSERT_TRUE(eventually([&] {
      return modbus_read_registers(plc.get(), reg::kResultBase, std::size(result), result) > 0 &&
             result[0] == id;
    }));
    EXPECT_EQ(result[1], 0);
    EXPECT_EQ(result[2], 1);
    EXPECT_EQ(result[3], 10 + id);
    const auto value = [&](int i) {
      const int o = reg::kSetpoint - reg::kResultBase + 2 * i;
      return cell::decodeFloat32({result[o], result[o + 1]}, cell::WordOrder::kAbcd);
    };
    EXPECT_NEAR(value(0), 400.0f + id, 1e-3);
    EXPECT_NEAR(value(2), 250.0f, 1e-3);
    EXPECT_NEAR(std::abs(value(3)), 180.0f, 1e-3);
    EXPECT_NEAR(value(5), 90.0f, 1e-3);
  }
  stop = true;
  cycle.join();
}

TEST_F(ModbusServerTest, SeveralClientsAtOnce) {
  startServer();
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      auto c = connectClient(port_);
      for (int i = 0; i < 200; ++i) {
        std::uint16_t block[reg::kRequestEnd - reg::kRequestBase];
        if (modbus_read_registers(c.get(), reg::kRequestBase, std::size(block), block) < 0) {
          ++failures;
        }
        if (t == 0 && modbus_write_register(c.get(), reg::kJob, i) != 1) ++failures;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(server_->stats().connections_accepted, 4u);
}

TEST_F(ModbusServerTest, AllowedClientsFilterBySourceAddress) {
  auto config = testConfig();
  config.allowed_clients = {"127.0.0.2"};
  startServer(config);
  {
    auto refused = connectClient(port_);  // from 127.0.0.1: accepted by TCP, then closed
    EXPECT_EQ(readOne(refused.get(), 0), -1);
  }
  EXPECT_EQ(server_->stats().rejected_not_allowed, 1u);
  RawSocket allowed(port_, "127.0.0.2");
  allowed.send(fc03Frame(1, reg::kMapVersion, 1));
  const auto reply = allowed.receive(11);
  ASSERT_EQ(reply.size(), 11u);
  EXPECT_EQ(reply[7], 3);
  EXPECT_EQ(reply[10], cell::kRegisterMapVersion);
}

TEST_F(ModbusServerTest, AllowedClientsAcceptPrefixes) {
  auto config = testConfig();
  config.allowed_clients = {"10.1.2.3", "127.0.0.0/8"};
  startServer(config);
  auto c = connectClient(port_);
  EXPECT_EQ(readOne(c.get(), reg::kMapVersion), cell::kRegisterMapVersion);
}

TEST_F(ModbusServerTest, ConnectionsBeyondMaxClientsAreClosed) {
  auto config = testConfig();
  config.max_clients = 2;
  config.evict_idle_after = milliseconds(60000);  // refusal, not replacement, is under test
  startServer(config);
  auto a = connectClient(port_);
  ASSERT_EQ(readOne(a.get(), 0), cell::kRegisterMapVersion);
  auto b = connectClient(port_);
  ASSERT_EQ(readOne(b.get(), 0), cell::kRegisterMapVersion);
  {
    auto third = connectClient(port_);
    EXPECT_EQ(readOne(third.get(), 0), -1);
  }
  EXPECT_EQ(server_->stats().rejected_too_many, 1u);
  EXPECT_EQ(readOne(a.get(), 0), cell::kRegisterMapVersion);
  EXPECT_EQ(readOne(b.get(), 0), cell::kRegisterMapVersion);
  a.reset();  // frees a slot
  ASSERT_TRUE(eventually([&] { return server_->stats().clients_now == 1; }));
  auto d = connectClient(port_);
  EXPECT_EQ(readOne(d.get(), 0), cell::kRegisterMapVersion);
}

TEST_F(ModbusServerTest, MisbehavingClientsDoNotBlockAWellBehavedOne) {
  auto config = testConfig();
  config.max_clients = 8;
  config.frame_timeout = milliseconds(30000);  // the half frame is completed later below
  startServer(config);
  RawSocket silent(port_);   // connects and never sends
  RawSocket partial(port_);  // sends half a frame and stops
  partial.send({0, 1, 0, 0, 0, 6, 1});
  RawSocket garbage(port_);
  garbage.send({0x47, 0x45, 0x54, 0x20, 0x2F, 0x20, 0x48, 0x54, 0x54, 0x50});  // "GET / HTTP"
  RawSocket resetter(port_);
  for (int i = 0; i < 20; ++i) resetter.send(fc03Frame(i, reg::kResultBase, 19));
  resetter.resetAbruptly();

  auto good = connectClient(port_);
  auto worst = Clock::duration::zero();
  for (int i = 0; i < 100; ++i) {
    const auto t0 = Clock::now();
    ASSERT_EQ(readOne(good.get(), reg::kMapVersion), cell::kRegisterMapVersion);
    worst = std::max(worst, Clock::now() - t0);
  }
  EXPECT_LT(worst, milliseconds(250));  // loose for a loaded machine; typically < 1 ms
  EXPECT_TRUE(garbage.closedByServer());
  EXPECT_GE(server_->stats().dropped_bad_frame, 1u);
  // The partial frame completes later and is answered: no state was lost or corrupted.
  partial.send({3, 0, 0, 0, 1});
  const auto reply = partial.receive(11);
  ASSERT_EQ(reply.size(), 11u);
  EXPECT_EQ(reply[10], cell::kRegisterMapVersion);
}

// A client that sends requests but never reads the replies fills its socket buffers; the server
// must drop it instead of blocking in send().
TEST_F(ModbusServerTest, ClientThatNeverReadsIsDroppedWithoutBlockingOthers) {
  startServer();
  RawSocket flooder(port_);
  const int small = 4096;
  ::setsockopt(flooder.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof(small));
  timeval send_timeout{0, 200000};
  ::setsockopt(flooder.fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof(send_timeout));
  std::vector<std::uint8_t> burst;
  for (int i = 0; i < 400; ++i) {
    const auto f = fc03Frame(static_cast<std::uint16_t>(i), reg::kResultBase, 19);
    burst.insert(burst.end(), f.begin(), f.end());
  }
  auto good = connectClient(port_);
  const auto deadline = Clock::now() + milliseconds(5000);
  while (server_->stats().dropped_send_failed == 0 && Clock::now() < deadline) {
    if (::send(flooder.fd, burst.data(), burst.size(), MSG_NOSIGNAL) < 0 && errno != EAGAIN) {
      break;  // dropped by the server
    }
    ASSERT_EQ(readOne(good.get(), reg::kMapVersion), cell::kRegisterMapVersion);
  }
  EXPECT_TRUE(eventually([&] { return server_->stats().dropped_send_failed == 1; }));
  const auto t0 = Clock::now();
  EXPECT_EQ(readOne(good.get(), reg::kMapVersion), cell::kRegisterMapVersion);
  EXPECT_LT(Clock::now() - t0, milliseconds(250));
}

TEST_F(ModbusServerTest, IdleConnectionsAreClosed) {
  auto config = testConfig();
  config.idle_timeout = milliseconds(200);
  startServer(config);
  RawSocket silent(port_);
  const auto t0 = Clock::now();
  EXPECT_TRUE(silent.closedByServer());
  EXPECT_LT(Clock::now() - t0, milliseconds(1500));
  EXPECT_EQ(server_->stats().dropped_idle, 1u);
}

// One byte of a frame every 100 ms: it never completes, so frame_timeout closes it, and the
// trickle does not count as activity for idle_timeout either.
TEST_F(ModbusServerTest, TricklingClientsAreClosedByTheFrameDeadlineAndTheIdleTimeout) {
  for (const bool frame_deadline : {true, false}) {
    auto config = testConfig();
    config.frame_timeout = frame_deadline ? milliseconds(300) : milliseconds(0);
    config.idle_timeout = frame_deadline ? milliseconds(0) : milliseconds(300);
    startServer(config);
    RawSocket trickler(port_);
    const auto frame = fc03Frame(7, reg::kMapVersion, 1);
    const auto t0 = Clock::now();
    bool closed = false;
    for (std::size_t i = 0; i < frame.size() - 1 && !closed; ++i) {
      closed = ::send(trickler.fd, &frame[i], 1, MSG_NOSIGNAL) != 1;
      std::this_thread::sleep_for(milliseconds(100));
      closed = closed || server_->stats().clients_now == 0;
    }
    EXPECT_TRUE(eventually([&] { return server_->stats().clients_now == 0; }))
        << (frame_deadline ? "frame_timeout" : "idle_timeout");
    EXPECT_LT(Clock::now() - t0, milliseconds(1500));
    const auto stats = server_->stats();
    EXPECT_EQ(frame_deadline ? stats.dropped_slow_frame : stats.dropped_idle, 1u);
    server_.reset();
  }
}

// Every slot held by connections that never complete a request: a PLC that reconnects still
// gets in at once, taking the slot of the longest idle one; a client that polls keeps its slot
// through a storm of new connections.
TEST_F(ModbusServerTest, IdleConnectionsCannotLockOutAReconnectingPlc) {
  auto config = testConfig();
  config.max_clients = 3;
  config.idle_timeout = milliseconds(0);
  config.frame_timeout = milliseconds(0);  // eviction alone is under test
  startServer(config);
  std::vector<std::unique_ptr<RawSocket>> squatters;
  for (int i = 0; i < 3; ++i) squatters.push_back(std::make_unique<RawSocket>(port_));
  squatters[1]->send({0, 1, 0, 0});  // half a header
  ASSERT_TRUE(eventually([&] { return server_->stats().clients_now == 3; }));
  std::this_thread::sleep_for(config.evict_idle_after + milliseconds(100));
  const auto t0 = Clock::now();
  auto plc = connectClient(port_);
  ASSERT_EQ(readOne(plc.get(), reg::kMapVersion), cell::kRegisterMapVersion);
  EXPECT_LT(Clock::now() - t0, milliseconds(1000));
  EXPECT_EQ(server_->stats().evicted, 1u);
  EXPECT_TRUE(squatters[0]->closedByServer());  // the first to connect had waited longest

  // The PLC polls every 20 ms while 40 connections come and go: it is never the one replaced.
  std::atomic<bool> storm_over{false};
  std::thread storm([&] {
    for (int i = 0; i < 40; ++i) {
      RawSocket s(port_);
      std::this_thread::sleep_for(milliseconds(30));
    }
    storm_over = true;
  });
  int failed_reads = 0;
  while (!storm_over) {
    if (readOne(plc.get(), reg::kMapVersion) != cell::kRegisterMapVersion) ++failed_reads;
    std::this_thread::sleep_for(milliseconds(20));
  }
  storm.join();
  EXPECT_EQ(failed_reads, 0);
  EXPECT_EQ(readOne(plc.get(), reg::kMapVersion), cell::kRegisterMapVersion);
}

// 0x83 is FC03's exception code: a client never sends it. libmodbus would answer 03 01, which
// reads as a normal FC03 reply, so the connection is closed without an answer.
TEST_F(ModbusServerTest, FunctionCodesWithTheExceptionBitCloseTheConnection) {
  startServer();
  for (const std::uint8_t function : {0x83, 0x80, 0xFF}) {
    RawSocket client(port_);
    auto frame = fc03Frame(9, reg::kMapVersion, 1);
    frame[7] = function;
    client.send(frame);
    EXPECT_TRUE(client.receive(1).empty()) << int{function};
  }
  EXPECT_TRUE(eventually([&] { return server_->stats().dropped_bad_frame == 3; }));
  EXPECT_EQ(server_->stats().requests, 0u);
}

// The pick cycle holds the CPU for long stretches (like image processing) and publishes now and
// then; reads must still be answered at once because the server never waits for the cycle.
TEST_F(ModbusServerTest, ReadLatencyStaysLowDuringALongCycle) {
  startServer();
  bank_.publishState(cell::CellState::kReady);
  std::atomic<bool> stop{false};
  constexpr auto kCycle = milliseconds(500);
  std::thread cycle([&] {
    std::uint64_t seen = 0;
    volatile double sink = 0;
    while (!stop) {
      const auto request = bank_.waitForRequest(seen, milliseconds(10));
      if (!request) continue;
      seen = request->generation;
      if (!bank_.beginRequest(*request)) continue;
      const auto end = Clock::now() + kCycle;
      while (Clock::now() < end && !stop) sink = sink + std::sin(sink + 1.0);  // busy CPU
      cell::CycleResult r;
      r.response_id = request->request_id;
      r.generation = request->generation;
      r.code = cell::ResultCode::kTargetNotFound;
      bank_.publishResult(r);
    }
  });
  std::thread heartbeat([&] {
    while (!stop) {
      bank_.tickHeartbeat();
      std::this_thread::sleep_for(milliseconds(10));
    }
  });
  auto plc = connectClient(port_);
  std::vector<double> latencies_ms;
  std::uint16_t request_id = 1;
  ASSERT_EQ(modbus_write_register(plc.get(), reg::kRequestId, request_id), 1);
  const auto end = Clock::now() + milliseconds(1500);
  while (Clock::now() < end) {
    std::uint16_t result[reg::kResultEnd - reg::kResultBase];
    const auto t0 = Clock::now();
    ASSERT_GT(modbus_read_registers(plc.get(), reg::kResultBase, std::size(result), result), 0);
    latencies_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (result[0] == request_id) {  // answered: start the next request
      ASSERT_EQ(modbus_write_register(plc.get(), reg::kRequestId, ++request_id), 1);
    }
  }
  stop = true;
  cycle.join();
  heartbeat.join();
  std::sort(latencies_ms.begin(), latencies_ms.end());
  const double median = latencies_ms[latencies_ms.size() / 2];
  const double p99 = latencies_ms[latencies_ms.size() * 99 / 100];
  const double worst = latencies_ms.back();
  std::cout << "FC03 result-block latency during " << kCycle.count()
            << " ms busy cycles: " << latencies_ms.size() << " reads, median " << median
            << " ms, p99 " << p99 << " ms, max " << worst << " ms; " << request_id << " requests\n";
  RecordProperty("latency_max_ms", std::to_string(worst));
  EXPECT_GE(request_id, 3);  // two long cycles completed
  // Bound well below the cycle length (a server that waited on the cycle would take ~500 ms),
  // loose enough for a loaded 2-core machine; typical numbers are printed above.
  EXPECT_LT(worst, 200.0);
}

TEST_F(ModbusServerTest, StopFromAnotherThreadWithClientsConnected) {
  startServer();
  auto c = connectClient(port_);
  ASSERT_EQ(readOne(c.get(), 0), cell::kRegisterMapVersion);
  RawSocket silent(port_);
  const auto t0 = Clock::now();
  std::thread stopper([&] { server_->stop(); });
  stopper.join();
  EXPECT_LT(Clock::now() - t0, milliseconds(1000));
  EXPECT_EQ(readOne(c.get(), 0), -1);
  EXPECT_TRUE(silent.closedByServer());
  server_->stop();  // idempotent
  server_.reset();
}

TEST(ModbusServerSetup, PortInUseIsATypedError) {
  RegisterBank bank;
  ModbusServer first(testConfig(), bank);
  auto config = testConfig();
  config.port = first.port();
  try {
    ModbusServer second(config, bank);
    FAIL() << "expected ModbusServerError";
  } catch (const ModbusServerError& e) {
    EXPECT_EQ(e.key(), "modbus.port");
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(config.port)),
              std::string::npos)
        << e.what();
  }
}

TEST(ModbusServerSetup, BadAddressesAreTypedErrors) {
  RegisterBank bank;
  auto config = testConfig();
  config.bind_address = "pickcell.local";
  EXPECT_THROW(ModbusServer(config, bank), ModbusServerError);
  config.bind_address = "192.0.2.1";  // TEST-NET-1: valid, but not an address of this machine
  try {
    ModbusServer server(config, bank);
    FAIL() << "expected ModbusServerError";
  } catch (const ModbusServerError& e) {
    EXPECT_EQ(e.key(), "modbus.bind_address");
  }
  config = testConfig();
  config.allowed_clients = {"127.0.0.1", "10.0.0.0/33"};
  EXPECT_THROW(ModbusServer(config, bank), ModbusServerError);
  config.allowed_clients = {"plc-1"};
  EXPECT_THROW(ModbusServer(config, bank), ModbusServerError);
  config = testConfig();
  config.max_clients = 0;
  EXPECT_THROW(ModbusServer(config, bank), ModbusServerError);
}

TEST(ModbusServerSetup, EncodingMustMatchTheBank) {
  cell::RegisterMapOptions options;
  options.word_order = cell::WordOrder::kCdab;
  RegisterBank bank(options);
  auto config = testConfig();
  EXPECT_THROW(ModbusServer(config, bank), ModbusServerError);
  config.float_word_order = cell::WordOrder::kCdab;
  EXPECT_NO_THROW(ModbusServer(config, bank));
}

}  // namespace
}  // namespace pickcell::drivers
