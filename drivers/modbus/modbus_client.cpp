#include "modbus/modbus_client.hpp"

#include <arpa/inet.h>
#include <modbus.h>

#include <cerrno>
#include <cstring>

namespace pickcell::drivers {
namespace {

// The protocol's limits of one FC03 / FC16 (the Modbus application protocol, 6.3 and 6.12).
constexpr std::uint16_t kMaxReadCount = 125;
constexpr std::uint16_t kMaxWriteCount = 123;

// libmodbus reports an exception answer as errno MODBUS_ENOBASE + the exception code.
int exceptionCodeOf(int error) {
  const int code = error - MODBUS_ENOBASE;
  return code >= MODBUS_EXCEPTION_ILLEGAL_FUNCTION && code < MODBUS_EXCEPTION_MAX ? code : 0;
}

std::string where(const ModbusClientConfig& config) {
  return config.host + ":" + std::to_string(config.port);
}

}  // namespace

struct ModbusClient::Impl {
  modbus_t* ctx = nullptr;
};

ModbusClient::ModbusClient(ModbusClientConfig config)
    : config_(std::move(config)), impl_(std::make_unique<Impl>()) {
  in_addr address{};
  // libmodbus only finds a bad address at connect, with a vague "Invalid argument".
  if (::inet_pton(AF_INET, config_.host.c_str(), &address) != 1) {
    throw ModbusClientError("Modbus client: host '" + config_.host +
                            "' is not an IPv4 address (a.b.c.d)");
  }
  if (config_.response_timeout.count() <= 0) {
    throw ModbusClientError("Modbus client: the response timeout must be > 0 ms");
  }
  impl_->ctx = modbus_new_tcp(config_.host.c_str(), config_.port);
  if (impl_->ctx == nullptr) {
    throw ModbusClientError("Modbus client for " + where(config_) + ": " + modbus_strerror(errno));
  }
  const auto ms = config_.response_timeout.count();
  modbus_set_response_timeout(impl_->ctx, static_cast<std::uint32_t>(ms / 1000),
                              static_cast<std::uint32_t>((ms % 1000) * 1000));
}

ModbusClient::~ModbusClient() {
  close();
  modbus_free(impl_->ctx);
}

bool ModbusClient::connect() {
  close();
  if (modbus_connect(impl_->ctx) != 0) {
    fail("cannot connect to " + where(config_));
    return false;
  }
  connected_ = true;
  return true;
}

void ModbusClient::close() {
  if (connected_) modbus_close(impl_->ctx);
  connected_ = false;
}

std::optional<std::vector<std::uint16_t>> ModbusClient::readHoldingRegisters(std::uint16_t address,
                                                                             std::uint16_t count) {
  if (count == 0 || count > kMaxReadCount) {
    error_ = "read of " + std::to_string(count) + " registers: 1.." +
             std::to_string(kMaxReadCount) + " per request";
    exception_ = 0;
    return std::nullopt;
  }
  if (!connected_) {
    error_ = "not connected to " + where(config_);
    exception_ = 0;
    return std::nullopt;
  }
  std::vector<std::uint16_t> words(count);
  if (modbus_read_registers(impl_->ctx, address, count, words.data()) != count) {
    fail("read of " + std::to_string(count) + " registers at " + std::to_string(address));
    return std::nullopt;
  }
  return words;
}

bool ModbusClient::writeRegisters(std::uint16_t address, std::span<const std::uint16_t> words) {
  if (words.empty() || words.size() > kMaxWriteCount) {
    error_ = "write of " + std::to_string(words.size()) + " registers: 1.." +
             std::to_string(kMaxWriteCount) + " per request";
    exception_ = 0;
    return false;
  }
  if (!connected_) {
    error_ = "not connected to " + where(config_);
    exception_ = 0;
    return false;
  }
  const int count = static_cast<int>(words.size());
  if (modbus_write_registers(impl_->ctx, address, count, words.data()) != count) {
    fail("write of " + std::to_string(count) + " registers at " + std::to_string(address));
    return false;
  }
  return true;
}

// Records errno's reason. After anything but an exception answer the connection is closed: a
// late answer to a timed-out request would otherwise be read as the next request's.
void ModbusClient::fail(const std::string& what) {
  const int error = errno;
  exception_ = exceptionCodeOf(error);
  error_ = what + ": " + modbus_strerror(error);
  if (exception_ == 0) close();
}

}  // namespace pickcell::drivers
