// Modbus/TCP client for tools that play the PLC (pickcell-sim-plc): holding registers only, one
// connection, blocking calls with a response timeout. Every libmodbus call of the product lives in
// drivers/, so the tools talk to pickcelld through this class instead of libmodbus itself.
//
// Failures are a status, not an exception (a lost link is an everyday event for a PLC): the call
// returns false / nullopt and lastError() says why, lastException() tells a Modbus exception
// answer (the server refused the request; the link is fine) from an I/O failure (timeout, reset).
// Not thread-safe: one thread per client.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace pickcell::drivers {

struct ModbusClientConfig {
  std::string host = "127.0.0.1";  ///< IPv4 address of the server
  std::uint16_t port = 1502;
  /// How long a request waits for its answer (also the connect timeout); > 0.
  std::chrono::milliseconds response_timeout{2000};
};

/// The client could not be set up at all (invalid host text, zero timeout, out of memory).
class ModbusClientError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ModbusClient {
 public:
  /// Does not connect yet. Throws ModbusClientError for a host that is not an IPv4 address or a
  /// response timeout that is not positive.
  explicit ModbusClient(ModbusClientConfig config);
  ~ModbusClient();  ///< closes the connection
  ModbusClient(const ModbusClient&) = delete;
  ModbusClient& operator=(const ModbusClient&) = delete;

  /// Opens the TCP connection (closing an open one first); false with lastError() on failure.
  bool connect();
  void close();
  bool connected() const { return connected_; }

  /// FC03: `count` (1..125) holding registers from `address`; nullopt on failure.
  std::optional<std::vector<std::uint16_t>> readHoldingRegisters(std::uint16_t address,
                                                                 std::uint16_t count);
  /// FC16: writes `words` (1..123 registers) from `address` in one request; false on failure.
  bool writeRegisters(std::uint16_t address, std::span<const std::uint16_t> words);

  /// Why the last call failed ("" until one failed).
  const std::string& lastError() const { return error_; }
  /// The Modbus exception code (1 illegal function, 2 illegal data address, ...) when the last
  /// failure was the server's exception answer; 0 when it was anything else (I/O, timeout, usage).
  int lastException() const { return exception_; }
  const ModbusClientConfig& config() const { return config_; }

 private:
  void fail(const std::string& what);

  ModbusClientConfig config_;
  struct Impl;  // holds libmodbus' context, kept out of this header
  std::unique_ptr<Impl> impl_;
  bool connected_ = false;
  std::string error_;
  int exception_ = 0;
};

}  // namespace pickcell::drivers
