// The register image shared by the Modbus server thread (PLC side) and the pick cycle.
//
// One mutex guards the whole image: every PLC read copies under it and every cycle-side update
// (a complete result, a state change) is one transaction under it, so a block read never sees
// half of one result and half of another. Nothing here blocks for longer than a copy of a few
// hundred words; the cycle does its image processing without the lock.
//
// Handshake guarantees enforced here, not left to the daemon:
//  - A PLC write that changes request_id to a value other than 0 starts a request: it latches the
//    request block (command, job, robot pose, id) as it is after that write and invalidates the
//    result in the same transaction (result_code = pending, values 0, response_id made different
//    from request_id). 0 is never a request (kNoRequest): writing it starts and cancels nothing.
//  - response_id == request_id only while the result registers hold the complete result that was
//    published for the current request; a result for an older request is refused (kStale).
//  - A PLC write touching any read-only or unmapped register is refused whole.
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <span>
#include <vector>

#include "cell/register_map.hpp"
#include "cell/requests.hpp"
#include "geometry/transform.hpp"

namespace pickcell::cell {

/// Modbus exception codes a PLC-side access can produce (values as on the wire).
enum class ModbusException : std::uint8_t {
  kNone = 0,
  kIllegalFunction = 1,
  kIllegalDataAddress = 2,
  kIllegalDataValue = 3,
};

/// request_id 0: no request. A PLC counter wraps 65535 -> 1; a trigger reset to 0 is ignored.
inline constexpr std::uint16_t kNoRequest = 0;

/// Modbus limits on one request's register count (FC03 / FC16).
inline constexpr std::uint16_t kMaxReadRegisters = 125;
inline constexpr std::uint16_t kMaxWriteRegisters = 123;

enum class PublishOutcome : std::uint8_t {
  kPublished,
  kStale,           ///< the PLC started another request meanwhile; nothing was changed
  kEncodingFailed,  ///< a value could not be encoded; published as kInternalError, values 0
};

class RegisterBank {
 public:
  /// Throws pickcell::InputError for invalid options (see validate()).
  explicit RegisterBank(const RegisterMapOptions& options = {});
  RegisterBank(const RegisterBank&) = delete;
  RegisterBank& operator=(const RegisterBank&) = delete;

  const RegisterMapOptions& options() const { return options_; }

  // ---- PLC side (the Modbus server) ----
  /// FC03: copies `count` registers from `address` into out[0..count). kIllegalDataValue for a
  /// count outside 1..125 or a too small `out`; kIllegalDataAddress if any address is unmapped.
  ModbusException plcRead(std::uint16_t address, std::uint16_t count,
                          std::span<std::uint16_t> out) const;
  /// FC06/FC16: writes all values or none. kIllegalDataValue for a count outside 1..123;
  /// kIllegalDataAddress if any address is unmapped or read-only.
  ModbusException plcWrite(std::uint16_t address, std::span<const std::uint16_t> values);

  // ---- cycle side (the daemon) ----
  /// Sets state and fault_code in one transaction. fault_code should be kSuccess (0) unless the
  /// state is fault or booting.
  void publishState(CellState state, ResultCode fault_code = ResultCode::kSuccess);
  /// Increments heartbeat (wrapping); call it every heartbeat_period_ms while healthy.
  void tickHeartbeat();

  /// The latest request started (the request block as latched when its request_id was written;
  /// all zero before the first); cheap, for polling.
  PlcRequest readRequest() const;
  /// Changes of request_id so far (PlcRequest::generation of the latest request).
  std::uint64_t requestGeneration() const;
  /// Blocks until the request generation differs from `seen_generation` or `timeout` passes;
  /// returns the new request, or nullopt on timeout or after wakeWaiters().
  std::optional<PlcRequest> waitForRequest(std::uint64_t seen_generation,
                                           std::chrono::milliseconds timeout) const;
  /// Wakes every waitForRequest() (e.g. on shutdown); they return nullopt.
  void wakeWaiters();

  /// Accepts a request: invalidates the result, sets active_request_id and state busy in one
  /// transaction. Returns false (and changes nothing) if the PLC has started a newer request
  /// since `request` was read; read again then.
  bool beginRequest(const PlcRequest& request);
  /// Publishes a complete result and `next_state` in one transaction, response_id included.
  PublishOutcome publishResult(const CycleResult& result, CellState next_state = CellState::kReady);

  /// Writes the commissioning block in one transaction. Values that the encoding cannot hold
  /// (beyond the scaled int32 range, not finite) are written saturated, or 0 for NaN; they are
  /// information for the PLC, never a setpoint.
  void publishCommissioning(const CommissioningRegisters& values);

  /// True from a publishResult() until a PLC read covers response_id: the answer has not been
  /// seen yet (a stopping daemon keeps serving until it has).
  bool resultUnread() const;

  /// A copy of registers [0, reg::kAddressSpan) (unmapped ones read 0); for tests and logs.
  std::vector<std::uint16_t> snapshot() const;

 private:
  enum class Slot : std::uint8_t { kUnmapped, kReadOnly, kWritable };

  void invalidateLocked(std::uint16_t new_request_id);
  void putRealLocked(std::uint16_t address, Words words);
  std::uint16_t latchedWord(std::uint16_t address) const;  // address in the request block
  Words informationWords(double value, double step) const;

  RegisterMapOptions options_;
  std::array<Slot, reg::kAddressSpan> slots_{};
  std::array<double, reg::kPoseValues> pose_steps_{};

  mutable std::mutex mutex_;
  mutable std::condition_variable request_changed_;
  std::array<std::uint16_t, reg::kAddressSpan> words_{};
  std::array<std::uint16_t, reg::kRequestEnd - reg::kRequestBase> latched_{};
  std::uint64_t generation_ = 0;
  mutable bool result_unread_ = false;  // see resultUnread(); a read is logically const
  std::uint64_t wake_count_ = 0;
};

}  // namespace pickcell::cell
