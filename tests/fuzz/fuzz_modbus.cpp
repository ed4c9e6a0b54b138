// libFuzzer target: the Modbus/TCP request handling (drivers/modbus/modbus_server.cpp: framing,
// FC03/06/16 decoding, the replies libmodbus builds) and the register bank behind it. The server
// has no socket-free entry point, so each input goes through a real server on 127.0.0.1 (port 0)
// to one real client connection: what a PLC or an attacker on the network can reach.
//
// Input: byte 0 picks the register-map options (encoding, word order, pose convention); the rest
// is the byte stream the client sends before it half-closes. Beside the sanitizers it checks:
//  - each reply answers the request at its place (transaction id, protocol 0, unit, the function
//    or function | 0x80 with exception 1..3) and has the length its function implies;
//  - a stream of well-formed frames gets exactly one reply per request (garbage may close it);
//  - the PLC cannot touch the read-only registers, and without a published result response_id
//    never equals request_id;
//  - the cycle side can then take the request the stream left, publish an answer, and the
//    setpoint registers hold the flange pose it published (or zeros with internal_error).
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <span>
#include <vector>

#include "cell/register_bank.hpp"
#include "geometry/pose_convention.hpp"
#include "modbus/modbus_server.hpp"

namespace {

using pickcell::cell::RegisterBank;
using pickcell::cell::RegisterMapOptions;
namespace reg = pickcell::cell::reg;
namespace cell = pickcell::cell;
namespace geometry = pickcell::geometry;

void check(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_modbus: check failed: %s\n", what);
  std::abort();
}

std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

RegisterMapOptions optionsFor(std::uint8_t selector) {
  constexpr std::array conventions = {geometry::PoseConvention::kXyzMmRpyDeg,
                                      geometry::PoseConvention::kXyzMRotvecRad,
                                      geometry::PoseConvention::kXyzMThetau};
  RegisterMapOptions o;
  o.encoding =
      (selector & 1) != 0 ? cell::ValueEncoding::kScaledInt32 : cell::ValueEncoding::kFloat32;
  o.word_order = (selector & 2) != 0 ? cell::WordOrder::kCdab : cell::WordOrder::kAbcd;
  o.pose_convention = conventions[(selector >> 2) % conventions.size()];
  return o;
}

// One request as the server must frame it (MBAP header, modbus_server.cpp's rules).
struct Request {
  std::uint16_t transaction = 0;
  std::uint8_t unit = 0;
  std::uint8_t function = 0;
  std::vector<std::uint8_t> data;  ///< the PDU after the function code
};

struct Framed {
  std::vector<Request> requests;
  bool garbage = false;  ///< a header the server must close the connection for
};

Framed frame(std::span<const std::uint8_t> stream) {
  Framed out;
  std::size_t at = 0;
  while (stream.size() - at >= 8) {
    const std::uint8_t* adu = stream.data() + at;
    const std::size_t length = be16(adu + 4);
    if (be16(adu + 2) != 0 || length < 2 || 6 + length > 260 || (adu[7] & 0x80) != 0) {
      out.garbage = true;
      break;
    }
    if (stream.size() - at < 6 + length) break;  // partial: no reply
    out.requests.push_back({be16(adu), adu[6], adu[7], {adu + 8, adu + 6 + length}});
    at += 6 + length;
  }
  return out;
}

// The reply `pdu` (function code first) is a valid answer to `request`.
void checkReply(const Request& request, std::span<const std::uint8_t> pdu) {
  check(!pdu.empty(), "empty reply PDU");
  const bool supported =
      request.function == 0x03 || request.function == 0x06 || request.function == 0x10;
  if (pdu[0] == (request.function | 0x80)) {
    check(pdu.size() == 2, "exception reply is not 2 bytes");
    check(pdu[1] >= 1 && pdu[1] <= 3, "exception code outside 1..3");
    check(supported || pdu[1] == 1, "unsupported function not answered illegal_function");
    return;
  }
  check(pdu[0] == request.function && supported, "reply function differs from the request's");
  const auto& d = request.data;
  if (request.function == 0x03) {
    check(d.size() == 4, "FC03 of a wrong length answered normally");
    const std::size_t n = be16(d.data() + 2);
    check(pdu.size() == 2 + 2 * n && pdu[1] == 2 * n, "FC03 reply byte count");
  } else if (request.function == 0x06) {
    check(d.size() == 4 && std::equal(d.begin(), d.end(), pdu.begin() + 1) && pdu.size() == 5,
          "FC06 reply is not the echo of the request");
  } else {
    check(d.size() >= 5 && pdu.size() == 5 && std::equal(d.begin(), d.begin() + 4, pdu.begin() + 1),
          "FC16 reply does not echo address and count");
  }
}

using Clock = std::chrono::steady_clock;

// poll() until an event or `deadline`; libFuzzer's watchdog timer interrupts system calls
// (SIGALRM), so EINTR only means "poll again". Returns the events, 0 at the deadline.
short waitFor(int fd, short events, Clock::time_point deadline) {
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    pollfd p{fd, events, 0};
    const int n = ::poll(&p, 1, static_cast<int>(std::max<std::int64_t>(left.count(), 0)));
    if (n > 0) return p.revents;
    if (n == 0) return 0;
    check(errno == EINTR, "poll");
  }
}

// A non-blocking TCP connection to 127.0.0.1:port.
int connectLoopback(std::uint16_t port, Clock::time_point deadline) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  check(fd >= 0, "socket");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    check(errno == EINPROGRESS || errno == EINTR, "connect");
    check(waitFor(fd, POLLOUT, deadline) != 0, "connect timed out");
    int error = 0;
    socklen_t len = sizeof(error);
    check(::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &len) == 0 && error == 0, "connect");
  }
  return fd;
}

// Complete MBAP frames at the start of `bytes`.
std::size_t completeFrames(const std::vector<std::uint8_t>& bytes) {
  std::size_t count = 0;
  for (std::size_t at = 0; bytes.size() - at >= 6;) {
    const std::size_t size = 6 + be16(bytes.data() + at + 4);
    if (bytes.size() - at < size) break;
    at += size;
    ++count;
  }
  return count;
}

// Sends `stream` and collects the replies until there are `expected` of them (a stream without
// garbage) or, after garbage, until the server closes the connection; then resets it. The
// client never sends a FIN, so no TIME_WAIT is left on either side: at hundreds of connections
// a second they would take every ephemeral port of the machine. Reads while sending, so that
// replies never back up into the server's send buffer.
std::vector<std::uint8_t> exchange(std::uint16_t port, std::span<const std::uint8_t> stream,
                                   std::optional<std::size_t> expected) {
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  const int fd = connectLoopback(port, deadline);
  std::vector<std::uint8_t> replies;
  std::size_t sent = 0;
  bool open = true;
  while (open && !(expected && sent == stream.size() && completeFrames(replies) >= *expected)) {
    const bool sending = sent < stream.size();
    const short ready = waitFor(fd, static_cast<short>(POLLIN | (sending ? POLLOUT : 0)), deadline);
    check(ready != 0, expected ? "a well-formed request was not answered within 5 s"
                               : "the server did not close the connection after garbage in 5 s");
    if ((ready & POLLOUT) != 0 && sending) {
      const ssize_t n = ::send(fd, stream.data() + sent, stream.size() - sent, MSG_NOSIGNAL);
      if (n > 0) sent += static_cast<std::size_t>(n);
      if (n < 0 && errno != EAGAIN && errno != EINTR) sent = stream.size();  // closed: stop
    }
    if ((ready & (POLLIN | POLLHUP | POLLERR)) != 0) {
      std::array<std::uint8_t, 4096> chunk{};
      const ssize_t n = ::recv(fd, chunk.data(), chunk.size(), 0);
      if (n > 0) replies.insert(replies.end(), chunk.begin(), chunk.begin() + n);
      open = n > 0 || (n < 0 && (errno == EAGAIN || errno == EINTR));
    }
  }
  const linger reset{1, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &reset, sizeof(reset));
  ::close(fd);
  return replies;
}

void checkReplies(const Framed& framed, const std::vector<std::uint8_t>& replies) {
  std::size_t at = 0;
  std::size_t index = 0;
  while (at < replies.size()) {
    check(replies.size() - at >= 8, "truncated reply header");
    const std::uint8_t* adu = replies.data() + at;
    const std::size_t length = be16(adu + 4);
    check(be16(adu + 2) == 0 && length >= 2 && replies.size() - at >= 6 + length, "reply MBAP");
    check(index < framed.requests.size(), "more replies than requests");
    const Request& request = framed.requests[index++];
    check(be16(adu) == request.transaction && adu[6] == request.unit, "reply ids differ");
    checkReply(request, {adu + 7, length - 1});
    at += 6 + length;
  }
  if (!framed.garbage) check(index == framed.requests.size(), "a well-formed request unanswered");
}

// What the PLC cannot change: everything outside the request block, except that writing a new
// request_id may move response_id away from it.
void checkReadOnly(const RegisterBank& bank, const RegisterMapOptions& options) {
  const RegisterBank fresh(options);
  const auto now = bank.snapshot();
  const auto initial = fresh.snapshot();
  for (std::size_t a = 0; a < now.size(); ++a) {
    if (a == reg::kResponseId || (a >= reg::kRequestBase && a < reg::kRequestEnd)) continue;
    check(now[a] == initial[a], "a PLC write changed a read-only register");
  }
  // (request_id 0 is no request: no PLC waits for an answer to it.)
  check(now[reg::kRequestId] == cell::kNoRequest || now[reg::kResponseId] != now[reg::kRequestId],
        "response_id == request_id, no result");
}

// The setpoint registers hold `published` (within the encoding's resolution).
void checkSetpoint(const std::vector<std::uint16_t>& words, const RegisterMapOptions& options,
                   const geometry::Transform& published) {
  const auto fields = cell::poseFields(options.pose_convention);
  std::vector<double> values;
  for (int i = 0; i < reg::kPoseValues; ++i) {
    const std::size_t a = reg::kSetpoint + 2 * static_cast<std::size_t>(i);
    values.push_back(cell::decodeReal({words[a], words[a + 1]}, options.encoding,
                                      options.word_order, cell::scaledStep(fields[i].unit)));
    check(std::isfinite(values.back()), "published setpoint value not finite");
  }
  const geometry::Transform read = geometry::fromValues(options.pose_convention, values);
  const double t = published.translation().norm();
  check((read.translation() - published.translation()).norm() <= 1e-6 * t + 0.01,
        "setpoint translation differs from the published one");
  check((read.linear() - published.linear()).cwiseAbs().maxCoeff() <= 1e-3,
        "setpoint rotation differs from the published one");
}

// The cycle side answers whatever request the stream left behind.
void checkCycleSide(RegisterBank& bank, const RegisterMapOptions& options) {
  const cell::PlcRequest request = bank.readRequest();
  if (request.generation == 0) return;
  check(bank.beginRequest(request), "beginRequest refused with no PLC write in between");
  cell::CycleResult result;
  result.response_id = request.request_id;
  result.generation = request.generation;
  result.code =
      request.base_T_flange ? cell::ResultCode::kSuccess : cell::ResultCode::kInvalidRobotPose;
  result.command = request.command;
  result.job = request.job;
  result.base_T_flange = request.base_T_flange.value_or(geometry::Transform::Identity());
  result.reprojection_rms_px = 0.25;
  const cell::PublishOutcome outcome = bank.publishResult(result);
  check(outcome != cell::PublishOutcome::kStale, "publishResult stale without a PLC write");
  const auto words = bank.snapshot();
  check(words[reg::kResponseId] == request.request_id, "response_id not the request's");
  const bool published = outcome == cell::PublishOutcome::kPublished;
  const auto code = published ? result.code : cell::ResultCode::kInternalError;
  check(words[reg::kResultCode] == static_cast<std::uint16_t>(code), "result_code");
  if (published && code == cell::ResultCode::kSuccess) {
    checkSetpoint(words, options, result.base_T_flange);
  } else {
    for (int a = reg::kSetpoint; a < reg::kSetpoint + 12; ++a)
      check(words[a] == 0, "setpoint != 0");
  }
  // A new request_id from the PLC takes the answer away in the same transaction.
  // 65535 wraps to 1: 0 is never a request.
  const auto plus_one = static_cast<std::uint16_t>(request.request_id + 1);
  const std::array<std::uint16_t, 1> next{plus_one == 0 ? std::uint16_t{1} : plus_one};
  check(bank.plcWrite(reg::kRequestId, next) == cell::ModbusException::kNone, "request_id write");
  const auto after = bank.snapshot();
  check(after[reg::kResultCode] == static_cast<std::uint16_t>(cell::ResultCode::kPending) &&
            after[reg::kResponseId] != next[0],
        "a new request_id did not invalidate the result");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const RegisterMapOptions options = optionsFor(data[0]);
  const std::span<const std::uint8_t> stream(data + 1, size - 1);
  RegisterBank bank(options);
  const Framed framed = frame(stream);
  std::vector<std::uint8_t> replies;
  {
    pickcell::drivers::ModbusServerConfig config;
    config.port = 0;
    config.float_word_order = options.word_order;
    config.value_encoding = options.encoding;
    pickcell::drivers::ModbusServer server(config, bank);
    server.start();
    replies = exchange(server.port(), stream,
                       framed.garbage ? std::nullopt : std::optional(framed.requests.size()));
  }  // stopped and joined: the bank is this thread's alone from here
  checkReplies(framed, replies);
  checkReadOnly(bank, options);
  checkCycleSide(bank, options);
  return 0;
}
