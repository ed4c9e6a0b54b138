#include "cell/register_bank.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pickcell::cell {
namespace {

// After invalidation response_id must not equal request_id, or a PLC would take the blank result
// registers for an answer.
std::uint16_t differentFrom(std::uint16_t id) {
  return static_cast<std::uint16_t>(id - 1);
}

}  // namespace

RegisterBank::RegisterBank(const RegisterMapOptions& options) : options_(options) {
  const auto map = registerMap(options_);  // validates
  for (const auto& info : map) {
    for (std::uint16_t i = 0; i < info.count; ++i) {
      slots_[info.address + i] = info.access == Access::kRead ? Slot::kReadOnly : Slot::kWritable;
    }
  }
  const auto fields = poseFields(options_.pose_convention);
  for (int i = 0; i < reg::kPoseValues; ++i) pose_steps_[i] = scaledStep(fields[i].unit);

  words_[reg::kMapVersion] = kRegisterMapVersion;
  words_[reg::kState] = static_cast<std::uint16_t>(CellState::kBooting);
  words_[reg::kValueEncoding] = static_cast<std::uint16_t>(options_.encoding);
  words_[reg::kWordOrder] = static_cast<std::uint16_t>(options_.word_order);
  words_[reg::kPoseConvention] = poseConventionCode(options_.pose_convention);
  words_[reg::kHeartbeatPeriodMs] = options_.heartbeat_period_ms;
  // request_id and response_id start at 0, which is never a request's id: no result yet, and
  // a PLC still waiting for an id from before a restart never sees it answered.
  words_[reg::kResponseId] = kNoRequest;
  words_[reg::kResultCode] = static_cast<std::uint16_t>(ResultCode::kPending);
  words_[reg::kCalibVerdict] = 0xFFFF;
  words_[reg::kNextPoseIndex] = 0xFFFF;
}

ModbusException RegisterBank::plcRead(std::uint16_t address, std::uint16_t count,
                                      std::span<std::uint16_t> out) const {
  if (count < 1 || count > kMaxReadRegisters || out.size() < count) {
    return ModbusException::kIllegalDataValue;
  }
  const std::uint32_t end = std::uint32_t{address} + count;
  if (end > reg::kAddressSpan) return ModbusException::kIllegalDataAddress;
  for (std::uint32_t a = address; a < end; ++a) {
    if (slots_[a] == Slot::kUnmapped) return ModbusException::kIllegalDataAddress;
  }
  const std::lock_guard lock(mutex_);
  std::copy_n(words_.begin() + address, count, out.begin());
  if (address <= reg::kResponseId && reg::kResponseId < end) result_unread_ = false;
  return ModbusException::kNone;
}

bool RegisterBank::resultUnread() const {
  const std::lock_guard lock(mutex_);
  return result_unread_;
}

ModbusException RegisterBank::plcWrite(std::uint16_t address,
                                       std::span<const std::uint16_t> values) {
  if (values.empty() || values.size() > kMaxWriteRegisters) {
    return ModbusException::kIllegalDataValue;
  }
  const std::uint32_t end = std::uint32_t{address} + static_cast<std::uint32_t>(values.size());
  if (end > reg::kAddressSpan) return ModbusException::kIllegalDataAddress;
  // Check everything before touching anything: a refused write changes nothing.
  for (std::uint32_t a = address; a < end; ++a) {
    if (slots_[a] != Slot::kWritable) return ModbusException::kIllegalDataAddress;
  }
  bool new_request = false;
  {
    const std::lock_guard lock(mutex_);
    const std::uint16_t old_id = words_[reg::kRequestId];
    std::copy(values.begin(), values.end(), words_.begin() + address);
    const std::uint16_t new_id = words_[reg::kRequestId];
    // 0 is "no request": a PLC resetting its trigger starts nothing and withdraws nothing.
    if (new_id != old_id && new_id != kNoRequest) {
      // The request is what the block holds now: a later write by another client (same id)
      // cannot change the command, job or pose of a request already started.
      std::copy(words_.begin() + reg::kRequestBase, words_.begin() + reg::kRequestEnd,
                latched_.begin());
      ++generation_;
      invalidateLocked(new_id);
      new_request = true;
    }
  }
  if (new_request) request_changed_.notify_all();
  return ModbusException::kNone;
}

void RegisterBank::publishState(CellState state, ResultCode fault_code) {
  const std::lock_guard lock(mutex_);
  words_[reg::kState] = static_cast<std::uint16_t>(state);
  words_[reg::kFaultCode] = static_cast<std::uint16_t>(fault_code);
}

void RegisterBank::tickHeartbeat() {
  const std::lock_guard lock(mutex_);
  words_[reg::kHeartbeat] = static_cast<std::uint16_t>(words_[reg::kHeartbeat] + 1);
}

std::uint16_t RegisterBank::latchedWord(std::uint16_t address) const {
  return latched_[static_cast<std::size_t>(address - reg::kRequestBase)];
}

PlcRequest RegisterBank::readRequest() const {
  PlcRequest request;
  {
    const std::lock_guard lock(mutex_);
    request.generation = generation_;
    request.request_id = latchedWord(reg::kRequestId);
    request.command = latchedWord(reg::kCommand);
    request.job = latchedWord(reg::kJob);
    for (int i = 0; i < reg::kPoseValues; ++i) {
      const auto at = static_cast<std::uint16_t>(reg::kRobotPose + 2 * i);
      request.robot_values[i] =
          decodeReal({latchedWord(at), latchedWord(static_cast<std::uint16_t>(at + 1))},
                     options_.encoding, options_.word_order, pose_steps_[i]);
    }
  }
  try {
    request.base_T_flange = geometry::fromValues(options_.pose_convention, request.robot_values);
  } catch (const std::invalid_argument&) {
    request.base_T_flange.reset();  // the cycle answers kInvalidRobotPose
  }
  return request;
}

std::uint64_t RegisterBank::requestGeneration() const {
  const std::lock_guard lock(mutex_);
  return generation_;
}

std::optional<PlcRequest> RegisterBank::waitForRequest(std::uint64_t seen_generation,
                                                       std::chrono::milliseconds timeout) const {
  {
    std::unique_lock lock(mutex_);
    const std::uint64_t wake_at_start = wake_count_;
    const bool changed = request_changed_.wait_for(lock, timeout, [&] {
      return generation_ != seen_generation || wake_count_ != wake_at_start;
    });
    if (!changed || generation_ == seen_generation) return std::nullopt;
  }
  return readRequest();
}

void RegisterBank::wakeWaiters() {
  {
    const std::lock_guard lock(mutex_);
    ++wake_count_;
  }
  request_changed_.notify_all();
}

void RegisterBank::invalidateLocked(std::uint16_t new_request_id) {
  // Keep the last answered id visible unless it would look like an answer to the new request.
  std::uint16_t response_id = words_[reg::kResponseId];
  if (response_id == new_request_id) response_id = differentFrom(new_request_id);
  std::fill(words_.begin() + reg::kResultBase, words_.begin() + reg::kResultEnd, 0);
  words_[reg::kResultCode] = static_cast<std::uint16_t>(ResultCode::kPending);
  words_[reg::kResponseId] = response_id;
}

bool RegisterBank::beginRequest(const PlcRequest& request) {
  const std::lock_guard lock(mutex_);
  if (request.generation != generation_) return false;
  invalidateLocked(request.request_id);
  words_[reg::kActiveRequestId] = request.request_id;
  words_[reg::kState] = static_cast<std::uint16_t>(CellState::kBusy);
  return true;
}

void RegisterBank::putRealLocked(std::uint16_t address, Words words) {
  words_[address] = words[0];
  words_[address + 1] = words[1];
}

PublishOutcome RegisterBank::publishResult(const CycleResult& result, CellState next_state) {
  // Encode before taking the lock; only copies happen under it.
  std::array<Words, reg::kPoseValues> setpoint{};
  bool encodable = true;
  if (result.code == ResultCode::kSuccess && result.carries_setpoint) {
    std::vector<double> values;
    try {
      values = geometry::toValues(options_.pose_convention, result.base_T_flange);
    } catch (const std::invalid_argument&) {
      encodable = false;
    }
    for (std::size_t i = 0; encodable && i < setpoint.size() && i < values.size(); ++i) {
      const auto e = encodeReal(values[i], options_.encoding, options_.word_order, pose_steps_[i]);
      setpoint[i] = e.words;
      encodable = e.status == EncodeStatus::kOk;
    }
  }
  const auto rms = encodeReal(result.reprojection_rms_px, options_.encoding, options_.word_order,
                              scaledStep("px"));
  encodable = encodable && rms.status == EncodeStatus::kOk;
  // Never hand a clamped or NaN target to the robot: report an internal error instead.
  const ResultCode code = encodable ? result.code : ResultCode::kInternalError;
  if (!encodable) setpoint = {};

  const std::lock_guard lock(mutex_);
  // Against the latest request started, not the register: a trigger reset to 0 meanwhile
  // (kNoRequest) leaves the running request's answer due.
  if (result.response_id != latchedWord(reg::kRequestId) || result.response_id == kNoRequest ||
      (result.generation != 0 && result.generation != generation_)) {
    return PublishOutcome::kStale;
  }
  words_[reg::kResultCode] = static_cast<std::uint16_t>(code);
  words_[reg::kResultCommand] = result.command;
  words_[reg::kResultJob] = result.job;
  for (int i = 0; i < reg::kPoseValues; ++i) putRealLocked(reg::kSetpoint + 2 * i, setpoint[i]);
  words_[reg::kCycleTimeMs] =
      static_cast<std::uint16_t>(std::min<std::uint32_t>(result.cycle_time_ms, 0xFFFF));
  putRealLocked(reg::kReprojectionRms, encodable ? rms.words : Words{});
  words_[reg::kResponseId] = result.response_id;
  words_[reg::kActiveRequestId] = result.response_id;  // also for answers without a cycle
  result_unread_ = true;
  words_[reg::kState] = static_cast<std::uint16_t>(next_state);
  if (next_state != CellState::kFault && next_state != CellState::kBooting) {
    words_[reg::kFaultCode] = 0;
  }
  return encodable ? PublishOutcome::kPublished : PublishOutcome::kEncodingFailed;
}

Words RegisterBank::informationWords(double value, double step) const {
  // Saturate rather than fail: these registers inform the PLC, they never move the robot.
  const double limit = options_.encoding == ValueEncoding::kScaledInt32 ? 2.0e9 * step : 3.0e38;
  const double clamped = std::isnan(value) ? 0.0 : std::clamp(value, -limit, limit);
  const auto encoded = encodeReal(clamped, options_.encoding, options_.word_order, step);
  return encoded.status == EncodeStatus::kOk ? encoded.words : Words{};
}

void RegisterBank::publishCommissioning(const CommissioningRegisters& v) {
  std::array<Words, reg::kPoseValues> next_pose{};
  if (v.next_pose_index) {
    std::vector<double> values;
    try {
      values = geometry::toValues(options_.pose_convention, v.next_pose);
    } catch (const std::invalid_argument&) {
      values.clear();
    }
    for (std::size_t i = 0; i < values.size() && i < next_pose.size(); ++i) {
      next_pose[i] = informationWords(values[i], pose_steps_[i]);
    }
  }
  const Words rms = informationWords(v.rms_px, scaledStep("px"));
  const Words sigma_mm = informationWords(v.sigma_mm, scaledStep("mm"));
  const Words sigma_deg = informationWords(v.sigma_deg, scaledStep("deg"));
  const Words predicted = informationWords(v.predicted_error_mm, scaledStep("mm"));
  const Words check_mm = informationWords(v.check_error_mm, scaledStep("mm"));
  const Words check_deg = informationWords(v.check_error_deg, scaledStep("deg"));

  const std::lock_guard lock(mutex_);
  words_[reg::kSampleCount] = v.sample_count;
  words_[reg::kSolveState] = static_cast<std::uint16_t>(v.solve_state);
  words_[reg::kSolveCount] = v.solve_count;
  words_[reg::kCalibVerdict] = v.verdict;
  words_[reg::kCalibOutliers] = v.outliers;
  words_[reg::kCalibSamplesUsed] = v.samples_used;
  putRealLocked(reg::kCalibRms, rms);
  putRealLocked(reg::kCalibSigmaMm, sigma_mm);
  putRealLocked(reg::kCalibSigmaDeg, sigma_deg);
  putRealLocked(reg::kCalibPredictedError, predicted);
  words_[reg::kCalibrationSource] = static_cast<std::uint16_t>(v.source);
  words_[reg::kDriftWarning] = v.drift_warning ? 1 : 0;
  putRealLocked(reg::kCheckErrorMm, check_mm);
  putRealLocked(reg::kCheckErrorDeg, check_deg);
  words_[reg::kNextPoseIndex] = v.next_pose_index.value_or(0xFFFF);
  for (int i = 0; i < reg::kPoseValues; ++i) putRealLocked(reg::kNextPose + 2 * i, next_pose[i]);
}

std::vector<std::uint16_t> RegisterBank::snapshot() const {
  const std::lock_guard lock(mutex_);
  return {words_.begin(), words_.end()};
}

}  // namespace pickcell::cell
