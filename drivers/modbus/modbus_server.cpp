#include "modbus/modbus_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <thread>

#include "modbus/client_rule.hpp"

namespace pickcell::drivers {
namespace {

using Clock = std::chrono::steady_clock;

// MBAP header: transaction id (2), protocol id (2, always 0), length (2, bytes after it), unit (1).
constexpr std::size_t kMbapPrefix = 6;
constexpr std::size_t kMaxAdu = 260;          // MODBUS_TCP_MAX_ADU_LENGTH
// An FC16 whose byte count says 2 x 124..127 registers is longer than an ADU may be (up to the
// header, function, address, quantity, byte count and 255 data bytes), yet its length field and
// byte count agree: it is a request with a quantity out of range, answered with exception 03.
constexpr std::size_t kFc16ByteCountAt = 12;  // offset of the byte count in an FC16 ADU
constexpr std::size_t kMaxFc16Frame = kFc16ByteCountAt + 1 + 255;
constexpr int kClientSendBuffer = 32 * 1024;  // bytes; a reply is at most 260
constexpr int kListenBacklog = 512;  // pending connections (the kernel caps it at somaxconn)
constexpr std::uint8_t kFcReadHolding = 0x03;
constexpr std::uint8_t kFcWriteSingle = 0x06;
constexpr std::uint8_t kFcWriteMultiple = 0x10;

std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((std::uint16_t{p[0]} << 8) | p[1]);
}

// An ADU longer than kMaxAdu that is still well formed: an FC16 whose length field and byte
// count agree. `size` bytes from `adu` are buffered.
bool isOversizedFc16(const std::uint8_t* adu, std::size_t size) {
  return size > kFc16ByteCountAt && size <= kMaxFc16Frame && adu[7] == kFcWriteMultiple &&
         size == kFc16ByteCountAt + 1 + adu[kFc16ByteCountAt];
}

std::string errnoText(int err) {
  return std::strerror(err);
}

// An `allowed_clients` entry, or ModbusServerError naming it and what is wrong.
ClientRule allowedClient(const std::string& text) {
  std::string why;
  const std::optional<ClientRule> rule = parseClientRule(text, &why);
  if (!rule) {
    throw ModbusServerError(
        "", 0, "modbus.allowed_clients",
        "'" + text + "' " + why + "; expected an IPv4 address a.b.c.d or a.b.c.d/prefix");
  }
  return *rule;
}

std::string addressText(const sockaddr_in& peer) {
  std::array<char, INET_ADDRSTRLEN> buf{};
  inet_ntop(AF_INET, &peer.sin_addr, buf.data(), buf.size());
  return buf.data();
}

struct Client {
  int fd = -1;
  std::string address;  ///< the IPv4 address: the connection log's rate-limit key
  std::string peer;     ///< address:port
  bool listed = false;  ///< named by a non-empty allowed_clients
  std::vector<std::uint8_t> buffer;
  Clock::time_point last_request;   ///< connect time, then each complete request's
  Clock::time_point frame_started;  ///< when the buffered partial frame's first byte came
};

}  // namespace

struct ModbusServer::Impl {
  ModbusServerConfig config;
  cell::RegisterBank& bank;
  std::vector<ClientRule> allowed;
  modbus_t* ctx = nullptr;
  modbus_mapping_t* mapping = nullptr;
  int listen_fd = -1;
  std::uint16_t bound_port = 0;
  std::array<int, 2> wake_pipe{-1, -1};

  std::mutex lifecycle_mutex;  // start/stop
  std::thread thread;
  std::atomic<bool> stopping{false};
  bool started = false;

  mutable std::mutex stats_mutex;
  ModbusServerStats stats;

  std::vector<Client> clients;
  io::EventRateLimiter connection_log;  // server thread only

  Impl(const ModbusServerConfig& c, cell::RegisterBank& b)
      : config(c), bank(b), connection_log(c.connection_log_limit) {}

  ~Impl() {
    for (auto& client : clients) ::close(client.fd);
    if (ctx != nullptr) {
      modbus_set_socket(ctx, -1);  // the client sockets are ours, closed above
      modbus_free(ctx);
    }
    if (mapping != nullptr) modbus_mapping_free(mapping);
    if (listen_fd >= 0) ::close(listen_fd);
    for (int fd : wake_pipe) {
      if (fd >= 0) ::close(fd);
    }
  }

  void log(const std::string& message) const {
    if (config.log) config.log(message);
  }

  // A connection event: logged unless the rate limit holds it back for the next summary.
  void logClient(const std::string& address, std::string_view kind, bool listed,
                 const std::string& message) {
    if (!config.log) return;
    if (connection_log.admit(address, kind, Clock::now(), listed)) log(message);
  }

  // The summary of held-back connection events, when due (or all of it, at the end).
  void logSuppressed(bool final_flush) {
    const auto summary = final_flush ? connection_log.flush() : connection_log.poll(Clock::now());
    if (summary) log(io::summaryText(*summary, "client connection events"));
  }

  template <typename F>
  void count(F&& update) {
    const std::lock_guard lock(stats_mutex);
    update(stats);
  }

  void setup() {
    const std::string where = config.bind_address + ":" + std::to_string(config.port);
    const auto& opts = bank.options();
    if (opts.word_order != config.float_word_order || opts.encoding != config.value_encoding) {
      throw ModbusServerError("", 0, "modbus.float_word_order",
                              "the Modbus config (" +
                                  std::string(cell::wordOrderName(config.float_word_order)) + ", " +
                                  std::string(cell::valueEncodingName(config.value_encoding)) +
                                  ") differs from the register bank's (" +
                                  std::string(cell::wordOrderName(opts.word_order)) + ", " +
                                  std::string(cell::valueEncodingName(opts.encoding)) +
                                  "); build the bank from the same settings");
    }
    if (config.max_clients < 1) {
      throw ModbusServerError(
          "", 0, "modbus.max_clients",
          "max_clients is " + std::to_string(config.max_clients) + "; expected at least 1");
    }
    for (const auto& text : config.allowed_clients) allowed.push_back(allowedClient(text));
    in_addr probe{};
    if (inet_pton(AF_INET, config.bind_address.c_str(), &probe) != 1) {
      throw ModbusServerError("", 0, "modbus.bind_address",
                              "'" + config.bind_address +
                                  "' is not an IPv4 address; expected e.g. 127.0.0.1 or 0.0.0.0");
    }
    ctx = modbus_new_tcp(config.bind_address.c_str(), config.port);
    if (ctx == nullptr) {
      throw ModbusServerError(
          "", 0, "modbus.bind_address",
          "cannot create a Modbus/TCP context for " + where + ": " + modbus_strerror(errno));
    }
    mapping = modbus_mapping_new(0, 0, cell::reg::kAddressSpan, 0);
    if (mapping == nullptr) {
      throw ModbusServerError("", 0, "modbus", "cannot allocate the Modbus register mapping");
    }
    // A deep accept queue: in a connect storm a short one is full whenever the PLC reconnects,
    // its SYN is dropped and it waits a whole SYN retransmission (1 s) to get in. Queued
    // connections cost little: the loop accepts them in order and refuses or evicts at once.
    listen_fd = modbus_tcp_listen(ctx, kListenBacklog);
    if (listen_fd < 0) {
      const int err = errno;
      const bool in_use = err == EADDRINUSE;
      throw ModbusServerError(
          "", 0, in_use ? "modbus.port" : "modbus.bind_address",
          "cannot listen on " + where + ": " + errnoText(err) +
              (in_use ? " (another Modbus server or pickcelld is running; choose another port)"
                      : " (is the address one of this machine's interfaces?)"));
    }
    // Non-blocking so that a connection reset between select() and accept() cannot hang us.
    ::fcntl(listen_fd, F_SETFL, ::fcntl(listen_fd, F_GETFL) | O_NONBLOCK);
    ::fcntl(listen_fd, F_SETFD, FD_CLOEXEC);
    sockaddr_in local{};
    socklen_t len = sizeof(local);
    if (::getsockname(listen_fd, reinterpret_cast<sockaddr*>(&local), &len) == 0) {
      bound_port = ntohs(local.sin_port);
    }
    if (::pipe2(wake_pipe.data(), O_NONBLOCK | O_CLOEXEC) != 0) {
      throw ModbusServerError("", 0, "modbus", "cannot create the stop pipe: " + errnoText(errno));
    }
  }

  bool isAllowed(const sockaddr_in& peer) const {
    if (allowed.empty()) return true;
    const std::uint32_t a = ntohl(peer.sin_addr.s_addr);
    return std::any_of(allowed.begin(), allowed.end(),
                       [&](const ClientRule& rule) { return rule.matches(a); });
  }

  void acceptPending() {
    for (;;) {
      sockaddr_in peer{};
      socklen_t len = sizeof(peer);
      const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &len,
                               SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR || errno == ECONNABORTED) continue;
        if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
          // Out of descriptors: the listener stays readable; pause instead of spinning.
          log(std::string("accept failed: ") + errnoText(errno));
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        return;  // EAGAIN: nothing more pending
      }
      const std::string address = addressText(peer);
      const std::string who = address + ":" + std::to_string(ntohs(peer.sin_port));
      if (!isAllowed(peer)) {
        count([](auto& s) { ++s.rejected_not_allowed; });  // before close: observers see it
        ::close(fd);
        logClient(address, "refused not allowed", false,
                  "client " + who + " refused: address not in allowed_clients");
        continue;
      }
      const bool listed = !allowed.empty();
      if (fd >= FD_SETSIZE ||
          (static_cast<int>(clients.size()) >= config.max_clients && !evictFor(who))) {
        count([](auto& s) { ++s.rejected_too_many; });
        ::close(fd);
        logClient(address, "refused max_clients", listed,
                  "client " + who + " refused: max_clients (" + std::to_string(config.max_clients) +
                      ") reached");
        continue;
      }
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
      // A fixed, small send buffer (no autotuning to megabytes): a client that stops reading its
      // replies fills it soon, send() fails, and the client is dropped.
      const int send_buffer = kClientSendBuffer;
      ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &send_buffer, sizeof(send_buffer));
      clients.push_back({fd, address, who, listed, {}, Clock::now(), {}});
      count([&](auto& s) {
        ++s.connections_accepted;
        s.clients_now = static_cast<int>(clients.size());
      });
      logClient(address, "connected", listed, "client " + who + " connected");
    }
  }

  // Frees the slot of the client longest without a complete request for `newcomer`, if that
  // client has been so for at least evict_idle_after. False when no slot could be freed.
  bool evictFor(const std::string& newcomer) {
    if (config.evict_idle_after.count() <= 0 || clients.empty()) return false;
    const auto oldest = std::min_element(
        clients.begin(), clients.end(),
        [](const Client& a, const Client& b) { return a.last_request < b.last_request; });
    if (Clock::now() - oldest->last_request < config.evict_idle_after) return false;
    count([](auto& s) { ++s.evicted; });
    drop(static_cast<std::size_t>(oldest - clients.begin()), "evicted",
         ("no request for the longest time, slot given to " + newcomer).c_str());
    return true;
  }

  // Answers one complete ADU. Returns false if the connection must be dropped.
  bool answer(int fd, const std::uint8_t* adu, std::size_t size) {
    modbus_set_socket(ctx, fd);
    const std::size_t pdu = size - kMbapPrefix - 1;  // function code + data
    const std::uint8_t function = adu[7];
    const std::uint8_t* data = adu + 8;
    auto exception = cell::ModbusException::kNone;
    std::array<std::uint16_t, cell::kMaxReadRegisters> values{};
    if (function == kFcReadHolding) {
      if (pdu != 5) {
        exception = cell::ModbusException::kIllegalDataValue;
      } else {
        const std::uint16_t address = be16(data);
        const std::uint16_t n = be16(data + 2);
        exception = bank.plcRead(address, n, values);
        if (exception == cell::ModbusException::kNone) {
          // The bank copied one snapshot under its lock; libmodbus formats it from the mapping.
          std::copy_n(values.begin(), n, mapping->tab_registers + address);
        }
      }
    } else if (function == kFcWriteSingle) {
      if (pdu != 5) {
        exception = cell::ModbusException::kIllegalDataValue;
      } else {
        const std::array<std::uint16_t, 1> value{be16(data + 2)};
        exception = bank.plcWrite(be16(data), value);
      }
    } else if (function == kFcWriteMultiple) {
      const std::uint16_t n = pdu >= 6 ? be16(data + 2) : 0;
      const std::size_t bytes = pdu >= 6 ? data[4] : 0;
      if (pdu < 6 || bytes != 2u * n || pdu != 6 + bytes || n < 1 || n > cell::kMaxWriteRegisters) {
        exception = cell::ModbusException::kIllegalDataValue;
      } else {
        for (std::uint16_t i = 0; i < n; ++i) values[i] = be16(data + 5 + 2 * i);
        exception = bank.plcWrite(be16(data), std::span(values.data(), n));
      }
    } else {
      exception = cell::ModbusException::kIllegalFunction;
    }
    int sent = 0;
    if (exception != cell::ModbusException::kNone) {
      sent = modbus_reply_exception(ctx, adu, static_cast<unsigned>(exception));
    } else {
      // Validated above and applied to the bank; libmodbus builds the normal response (for
      // writes it also copies the values into its scratch mapping, which nobody reads).
      sent = modbus_reply(ctx, adu, static_cast<int>(size), mapping);
    }
    count([&](auto& s) {
      ++s.requests;
      if (exception != cell::ModbusException::kNone) ++s.exceptions;
    });
    return sent > 0;
  }

  enum class Drop { kNone, kPeerClosed, kBadFrame, kSendFailed };

  Drop serve(Client& client) {
    std::array<std::uint8_t, 512> chunk{};
    const ssize_t got = ::recv(client.fd, chunk.data(), chunk.size(), 0);
    if (got == 0) return Drop::kPeerClosed;
    if (got < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return Drop::kNone;
      return Drop::kPeerClosed;  // reset
    }
    const auto now = Clock::now();
    if (client.buffer.empty()) client.frame_started = now;
    client.buffer.insert(client.buffer.end(), chunk.begin(), chunk.begin() + got);
    std::size_t used = 0;
    while (client.buffer.size() - used >= kMbapPrefix + 2) {
      const std::uint8_t* adu = client.buffer.data() + used;
      const std::uint16_t protocol = be16(adu + 2);
      const std::uint16_t length = be16(adu + 4);
      // A TCP stream cannot be resynchronised after garbage: close it, the client reconnects.
      // A function code with bit 0x80 set is an exception response, never a request; libmodbus
      // would answer it with a frame a client reads as a normal reply, so close instead.
      const std::size_t size = kMbapPrefix + length;
      const bool oversized = size > kMaxAdu;
      if (protocol != 0 || length < 2 || (adu[7] & 0x80) != 0 ||
          (oversized && (adu[7] != kFcWriteMultiple || size > kMaxFc16Frame))) {
        return Drop::kBadFrame;
      }
      if (client.buffer.size() - used < size) break;  // partial frame: wait for the rest
      if (oversized && !isOversizedFc16(adu, size)) return Drop::kBadFrame;
      if (!answer(client.fd, adu, size)) return Drop::kSendFailed;
      used += size;
      client.last_request = now;
      client.frame_started = now;  // what is left starts the next frame
    }
    client.buffer.erase(client.buffer.begin(), client.buffer.begin() + used);
    return Drop::kNone;
  }

  // `kind` names the reason in the rate limit's summary ("closed idle_timeout").
  void drop(std::size_t index, std::string_view kind, const char* why) {
    const Client& client = clients[index];
    logClient(client.address, kind, client.listed, "client " + client.peer + " closed: " + why);
    const int fd = clients[index].fd;
    clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(index));
    count([&](auto& s) { s.clients_now = static_cast<int>(clients.size()); });
    ::close(fd);
  }

  // Closes connections past idle_timeout (no complete request) or frame_timeout (a partial
  // frame that does not complete).
  void dropExpired() {
    const auto now = Clock::now();
    for (std::size_t i = clients.size(); i-- > 0;) {
      const Client& c = clients[i];
      if (config.frame_timeout.count() > 0 && !c.buffer.empty() &&
          now - c.frame_started > config.frame_timeout) {
        count([](auto& s) { ++s.dropped_slow_frame; });
        drop(i, "closed frame_timeout", "request not completed within frame_timeout");
      } else if (config.idle_timeout.count() > 0 && now - c.last_request > config.idle_timeout) {
        count([](auto& s) { ++s.dropped_idle; });
        drop(i, "closed idle_timeout", "idle timeout");
      }
    }
  }

  void run() {
    while (!stopping.load()) {
      fd_set readable;
      FD_ZERO(&readable);
      FD_SET(listen_fd, &readable);
      FD_SET(wake_pipe[0], &readable);
      int max_fd = std::max(listen_fd, wake_pipe[0]);
      for (const auto& c : clients) {
        FD_SET(c.fd, &readable);
        max_fd = std::max(max_fd, c.fd);
      }
      timeval tick{0, 100000};  // wake up regularly to close idle connections
      const int ready = ::select(max_fd + 1, &readable, nullptr, nullptr, &tick);
      if (ready < 0) {
        if (errno == EINTR) continue;
        log(std::string("select failed: ") + errnoText(errno));
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      if (FD_ISSET(wake_pipe[0], &readable)) {
        std::array<char, 16> sink{};
        while (::read(wake_pipe[0], sink.data(), sink.size()) > 0) {
        }
      }
      if (stopping.load()) break;
      // Serve the clients that were ready in this round, then accept (new clients are not in
      // `readable`).
      for (std::size_t i = clients.size(); i-- > 0;) {
        if (!FD_ISSET(clients[i].fd, &readable)) continue;
        switch (serve(clients[i])) {
          case Drop::kNone:
            break;
          case Drop::kPeerClosed:
            count([](auto& s) { ++s.closed_by_peer; });
            drop(i, "closed by peer", "by peer");
            break;
          case Drop::kBadFrame:
            count([](auto& s) { ++s.dropped_bad_frame; });
            drop(i, "closed bad frame", "bad Modbus/TCP frame");
            break;
          case Drop::kSendFailed:
            count([](auto& s) { ++s.dropped_send_failed; });
            drop(i, "closed send failed", "reply could not be sent");
            break;
        }
      }
      dropExpired();
      if (FD_ISSET(listen_fd, &readable)) acceptPending();
      logSuppressed(false);
    }
    for (std::size_t i = clients.size(); i-- > 0;)
      drop(i, "closed server stopping", "server stopping");
    logSuppressed(true);
  }
};

ModbusServer::ModbusServer(const ModbusServerConfig& config, cell::RegisterBank& bank)
    : impl_(std::make_unique<Impl>(config, bank)) {
  impl_->setup();
}

ModbusServer::~ModbusServer() {
  stop();
}

void ModbusServer::start() {
  const std::lock_guard lock(impl_->lifecycle_mutex);
  if (impl_->started) throw std::logic_error("ModbusServer::start called twice");
  impl_->started = true;
  impl_->thread = std::thread([impl = impl_.get()] {
    try {
      impl->run();
    } catch (const std::exception& e) {
      // Only allocation failures can get here; the PLC then sees a dead heartbeat.
      impl->log(std::string("Modbus server thread failed: ") + e.what());
    }
  });
}

void ModbusServer::stop() {
  const std::lock_guard lock(impl_->lifecycle_mutex);
  impl_->stopping.store(true);
  const char byte = 1;
  [[maybe_unused]] const auto written = ::write(impl_->wake_pipe[1], &byte, 1);
  if (impl_->thread.joinable()) impl_->thread.join();
  // Connections still waiting in the backlog are reset, and new ones refused.
  if (impl_->listen_fd >= 0) {
    ::close(impl_->listen_fd);
    impl_->listen_fd = -1;
  }
}

std::uint16_t ModbusServer::port() const {
  return impl_->bound_port;
}

ModbusServerStats ModbusServer::stats() const {
  const std::lock_guard lock(impl_->stats_mutex);
  return impl_->stats;
}

}  // namespace pickcell::drivers
