// Modbus/TCP server that exposes a cell::RegisterBank to PLCs.
//
// One thread runs a select() loop over the listening socket and every client socket; it never
// waits on the pick cycle (the bank's lock only guards copies), so a read is answered within
// milliseconds while an image is being processed. Requests are framed here from the MBAP header
// (not with modbus_receive, which blocks on a partial frame for its byte timeout), then answered
// with libmodbus' modbus_reply / modbus_reply_exception. Supported: FC03, FC06, FC16; any other
// function gets exception 01.
//
// Misbehaving clients only hurt themselves: garbage (a bad MBAP header, or a function code with
// the exception bit 0x80 set, which no client may send) closes that connection, a frame that is
// not complete within frame_timeout closes it, a connection without a complete request for
// idle_timeout is closed (trickled bytes do not count), connections from addresses not allowed
// are closed at once, and a client that does not read its replies is dropped when its socket
// buffer is full. When all max_clients slots are taken, a newcomer takes the slot of the client
// longest without a complete request, provided that is at least evict_idle_after; otherwise it
// is closed at once. So idle or trickling connections cannot lock a reconnecting PLC out, and a
// PLC that polls more often than evict_idle_after cannot be pushed out by a connection storm.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cell/register_bank.hpp"
#include "io/errors.hpp"
#include "io/event_rate_limiter.hpp"

namespace pickcell::drivers {

struct ModbusServerConfig {
  /// IPv4 address to listen on. "127.0.0.1" (default) accepts local clients only; "0.0.0.0"
  /// listens on every interface; on a cell use the address of the PLC network interface.
  std::string bind_address = "127.0.0.1";
  /// TCP port. Default 1502 so no root is needed; use 502, the Modbus standard, on a cell.
  /// 0 picks a free port (tests); port() tells which.
  std::uint16_t port = 1502;
  /// Client IPv4 addresses allowed to connect, each "a.b.c.d" or "a.b.c.d/prefix" (the form
  /// parseClientRule in modbus/client_rule.hpp reads). Empty (default) allows any client.
  std::vector<std::string> allowed_clients;
  /// Simultaneous connections (default 4: PLC, HMI, a diagnostic tool, one spare); further
  /// connections are accepted and closed at once.
  int max_clients = 4;
  /// A connection that sends nothing for this long is closed (default 60 s; 0 = never). This
  /// frees slots held by half-open connections (a PLC that lost power or its cable).
  std::chrono::milliseconds idle_timeout{60000};
  /// A request's bytes must all arrive within this time of its first byte (default 1 s: a
  /// frame is at most 260 bytes); otherwise the connection is closed. 0 = no limit.
  std::chrono::milliseconds frame_timeout{1000};
  /// With every slot taken, a new connection replaces the client that has gone longest without a
  /// complete request, if that is at least this long (default 0.5 s). 0 = never replace.
  std::chrono::milliseconds evict_idle_after{500};
  /// Must match the bank's RegisterMapOptions; the constructor checks (it is here because
  /// integrators set it with the rest of the Modbus settings).
  cell::WordOrder float_word_order = cell::WordOrder::kAbcd;
  cell::ValueEncoding value_encoding = cell::ValueEncoding::kFloat32;
  /// Optional sink for connection events ("client 10.0.0.5:50123 connected"); called from the
  /// server thread, must not block.
  std::function<void(const std::string&)> log;
  /// Connection events (connected, closed, refused) are rate-limited per client address: a
  /// connection storm logs its first events and then one summary counting them by kind
  /// ("1670 connected, 1671 closed by peer, 3 evicted"), not a line per connect. Addresses
  /// named in a non-empty allowed_clients (the PLC) keep their own budget however many other
  /// addresses storm.
  io::RateLimitSettings connection_log_limit;
};

/// Setup failed: bad address, port in use, mismatching options. key() names the config key.
class ModbusServerError : public InputError {
 public:
  using InputError::InputError;
};

struct ModbusServerStats {
  std::uint64_t connections_accepted = 0;
  std::uint64_t rejected_not_allowed = 0;  ///< address not in allowed_clients
  std::uint64_t rejected_too_many = 0;     ///< max_clients reached
  std::uint64_t dropped_bad_frame = 0;     ///< garbage or malformed MBAP header
  std::uint64_t dropped_idle = 0;          ///< idle_timeout
  std::uint64_t dropped_slow_frame = 0;    ///< frame_timeout
  std::uint64_t evicted = 0;               ///< slot given to a newcomer (evict_idle_after)
  std::uint64_t dropped_send_failed = 0;   ///< reply could not be sent (peer not reading / gone)
  std::uint64_t closed_by_peer = 0;
  std::uint64_t requests = 0;    ///< complete requests answered (incl. exceptions)
  std::uint64_t exceptions = 0;  ///< of those, answered with an exception
  int clients_now = 0;
};

class ModbusServer {
 public:
  /// Binds and listens; throws ModbusServerError with the address, port and OS reason. The bank
  /// must outlive the server.
  ModbusServer(const ModbusServerConfig& config, cell::RegisterBank& bank);
  ~ModbusServer();  ///< stops the thread and closes every socket
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  /// Starts serving in its own thread. Throws std::logic_error if already started.
  void start();
  /// Stops the thread and closes all connections; safe from any thread, idempotent.
  void stop();
  /// The port actually listened on (useful with config port 0).
  std::uint16_t port() const;
  ModbusServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickcell::drivers
