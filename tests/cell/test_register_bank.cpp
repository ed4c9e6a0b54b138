#include "cell/register_bank.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "geometry/pose_convention.hpp"

namespace pickcell::cell {
namespace {

using geometry::PoseConvention;
using std::chrono::milliseconds;

void plcWriteOne(RegisterBank& bank, std::uint16_t address, std::uint16_t value) {
  const std::array<std::uint16_t, 1> v{value};
  ASSERT_EQ(bank.plcWrite(address, v), ModbusException::kNone);
}

std::uint16_t plcReadOne(const RegisterBank& bank, std::uint16_t address) {
  std::array<std::uint16_t, 1> v{};
  EXPECT_EQ(bank.plcRead(address, 1, v), ModbusException::kNone);
  return v[0];
}

// What a PLC does: write the robot pose in the bank's encoding.
void plcWritePose(RegisterBank& bank, const std::array<double, 6>& values) {
  const auto& o = bank.options();
  const auto fields = poseFields(o.pose_convention);
  std::array<std::uint16_t, 12> words{};
  for (int i = 0; i < 6; ++i) {
    const auto e = encodeReal(values[i], o.encoding, o.word_order, scaledStep(fields[i].unit));
    words[2 * i] = e.words[0];
    words[2 * i + 1] = e.words[1];
  }
  ASSERT_EQ(bank.plcWrite(reg::kRobotPose, words), ModbusException::kNone);
}

double readReal(const RegisterBank& bank, std::uint16_t address, double step) {
  std::array<std::uint16_t, 2> w{};
  EXPECT_EQ(bank.plcRead(address, 2, w), ModbusException::kNone);
  const auto& o = bank.options();
  return decodeReal({w[0], w[1]}, o.encoding, o.word_order, step);
}

TEST(RegisterBank, StartsBootingWithNoResult) {
  RegisterBank bank;
  EXPECT_EQ(plcReadOne(bank, reg::kMapVersion), kRegisterMapVersion);
  EXPECT_EQ(plcReadOne(bank, reg::kState), 0);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 0xFFFF);
  // Both 0, which is never a request's id: no PLC waits for it, so nothing looks answered.
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), kNoRequest);
  EXPECT_EQ(plcReadOne(bank, reg::kRequestId), kNoRequest);
  EXPECT_EQ(plcReadOne(bank, reg::kHeartbeatPeriodMs), 100);
  bank.tickHeartbeat();
  bank.tickHeartbeat();
  EXPECT_EQ(plcReadOne(bank, reg::kHeartbeat), 2);
  bank.publishState(CellState::kFault, ResultCode::kCameraFault);
  EXPECT_EQ(plcReadOne(bank, reg::kState), 3);
  EXPECT_EQ(plcReadOne(bank, reg::kFaultCode), 6);
}

TEST(RegisterBank, StatusRegistersShowTheEncoding) {
  RegisterMapOptions o;
  o.encoding = ValueEncoding::kScaledInt32;
  o.word_order = WordOrder::kCdab;
  o.pose_convention = PoseConvention::kXyzMThetau;
  RegisterBank bank(o);
  EXPECT_EQ(plcReadOne(bank, reg::kValueEncoding), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kWordOrder), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kPoseConvention), 3);
}

TEST(RegisterBank, ReadsOfUnmappedAddressesAreRefused) {
  RegisterBank bank;
  std::array<std::uint16_t, 130> out{};
  EXPECT_EQ(bank.plcRead(0, reg::kStatusEnd, out), ModbusException::kNone);
  EXPECT_EQ(bank.plcRead(0, reg::kStatusEnd + 1, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(reg::kStatusEnd, 1, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(reg::kResultBase, reg::kResultEnd - reg::kResultBase, out),
            ModbusException::kNone);
  EXPECT_EQ(bank.plcRead(99, 2, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(reg::kRequestEnd - 1, 1, out), ModbusException::kNone);
  EXPECT_EQ(bank.plcRead(reg::kRequestEnd, 1, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(65535, 1, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(65500, 100, out), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcRead(0, 0, out), ModbusException::kIllegalDataValue);
  EXPECT_EQ(bank.plcRead(0, 126, out), ModbusException::kIllegalDataValue);
}

TEST(RegisterBank, RefusedWritesChangeNothing) {
  RegisterBank bank;
  plcWriteOne(bank, reg::kJob, 7);
  const auto before = bank.snapshot();
  const std::uint64_t generation = bank.requestGeneration();
  const std::array<std::uint16_t, 1> one{42};
  for (std::uint16_t a : {reg::kState, reg::kHeartbeat, reg::kResponseId, reg::kResultCode,
                          reg::kSetpoint, std::uint16_t{50}, reg::kRequestEnd}) {
    EXPECT_EQ(bank.plcWrite(a, one), ModbusException::kIllegalDataAddress) << a;
  }
  // FC16 over writable and read-only/unmapped registers: refused whole, even its writable part.
  std::vector<std::uint16_t> span(reg::kRequestEnd - reg::kResultBase, 0x5555);
  EXPECT_EQ(bank.plcWrite(reg::kResultBase, span), ModbusException::kIllegalDataAddress);
  std::vector<std::uint16_t> tail(reg::kRequestEnd - reg::kRequestBase + 1, 0x5555);
  EXPECT_EQ(bank.plcWrite(reg::kRequestBase, tail), ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcWrite(65535, std::vector<std::uint16_t>(2, 1)),
            ModbusException::kIllegalDataAddress);
  EXPECT_EQ(bank.plcWrite(reg::kCommand, std::vector<std::uint16_t>(124, 1)),
            ModbusException::kIllegalDataValue);
  EXPECT_EQ(bank.plcWrite(reg::kCommand, {}), ModbusException::kIllegalDataValue);
  EXPECT_EQ(bank.snapshot(), before);
  EXPECT_EQ(bank.requestGeneration(), generation);
  // The exact request block is writable in one FC16.
  std::vector<std::uint16_t> block(reg::kRequestEnd - reg::kRequestBase, 3);
  EXPECT_EQ(bank.plcWrite(reg::kRequestBase, block), ModbusException::kNone);
  EXPECT_EQ(plcReadOne(bank, reg::kJob), 3);
}

TEST(RegisterBank, RequestDecodesThePoseInEveryEncoding) {
  const std::array<double, 6> pose{412.5, -120.25, 301.0, 170.5, -12.25, 33.0};
  const auto expected = geometry::fromXyzMmRpyDeg({412.5, -120.25, 301.0, 170.5, -12.25, 33.0});
  for (auto encoding : {ValueEncoding::kFloat32, ValueEncoding::kScaledInt32}) {
    for (auto order : {WordOrder::kAbcd, WordOrder::kCdab}) {
      RegisterMapOptions o;
      o.encoding = encoding;
      o.word_order = order;
      RegisterBank bank(o);
      plcWriteOne(bank, reg::kCommand, 1);
      plcWriteOne(bank, reg::kJob, 12);
      plcWritePose(bank, pose);
      EXPECT_EQ(bank.requestGeneration(), 0u);  // parameters alone start nothing
      plcWriteOne(bank, reg::kRequestId, 1);
      const auto request = bank.readRequest();
      EXPECT_EQ(request.generation, 1u);
      EXPECT_EQ(request.request_id, 1);
      EXPECT_EQ(request.command, 1);
      EXPECT_EQ(request.job, 12);
      for (int i = 0; i < 6; ++i) EXPECT_NEAR(request.robot_values[i], pose[i], 1e-4);
      ASSERT_TRUE(request.base_T_flange);
      EXPECT_LT(geometry::translationDistance(*request.base_T_flange, expected), 1e-3);
      EXPECT_LT(geometry::rotationAngleDeg(*request.base_T_flange, expected), 1e-3);
    }
  }
}

TEST(RegisterBank, RotationVectorPoseInMetresAndScaledMicrometres) {
  RegisterMapOptions o;
  o.encoding = ValueEncoding::kScaledInt32;
  o.pose_convention = PoseConvention::kXyzMRotvecRad;
  RegisterBank bank(o);
  const std::array<double, 6> values{0.4125, -0.1202, 0.301, 0.1, -2.9, 0.2};
  plcWritePose(bank, values);
  plcWriteOne(bank, reg::kRequestId, 1);
  const auto request = bank.readRequest();
  ASSERT_TRUE(request.base_T_flange);
  const auto expected = geometry::fromValues(PoseConvention::kXyzMRotvecRad, values);
  EXPECT_LT(geometry::translationDistance(*request.base_T_flange, expected), 1e-3);  // mm
}

TEST(RegisterBank, NonFinitePoseIsReportedAsNoPose) {
  RegisterBank bank;
  plcWritePose(bank, {1, 2, 3, std::nan(""), 0, 0});
  plcWriteOne(bank, reg::kRequestId, 1);
  EXPECT_FALSE(bank.readRequest().base_T_flange);
}

TEST(RegisterBank, FullHandshakeNeverShowsAStaleResult) {
  RegisterBank bank;
  bank.publishState(CellState::kReady);
  plcWriteOne(bank, reg::kCommand, 1);
  plcWriteOne(bank, reg::kJob, 4);
  plcWritePose(bank, {400, 0, 300, 180, 0, 0});
  plcWriteOne(bank, reg::kRequestId, 1);
  auto request = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(request));
  EXPECT_EQ(plcReadOne(bank, reg::kState), 2);
  EXPECT_EQ(plcReadOne(bank, reg::kActiveRequestId), 1);
  EXPECT_NE(plcReadOne(bank, reg::kResponseId), 1);

  CycleResult result;
  result.response_id = request.request_id;
  result.generation = request.generation;
  result.code = ResultCode::kSuccess;
  result.command = request.command;
  result.job = request.job;
  result.base_T_flange = geometry::fromXyzMmRpyDeg({510.25, -30.5, 120.0, 179.0, 1.5, -90.0});
  result.cycle_time_ms = 180;
  result.reprojection_rms_px = 0.31;
  EXPECT_EQ(bank.publishResult(result), PublishOutcome::kPublished);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 0);
  EXPECT_EQ(plcReadOne(bank, reg::kResultJob), 4);
  EXPECT_EQ(plcReadOne(bank, reg::kCycleTimeMs), 180);
  EXPECT_EQ(plcReadOne(bank, reg::kState), 1);
  const double expected[] = {510.25, -30.5, 120.0, 179.0, 1.5, -90.0};
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(readReal(bank, reg::kSetpoint + 2 * i, 0), expected[i], 1e-3) << i;
  }
  EXPECT_NEAR(readReal(bank, reg::kReprojectionRms, 0), 0.31, 1e-6);

  // A new request wipes the old result in the same write: no stale setpoint remains readable.
  plcWriteOne(bank, reg::kRequestId, 2);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 0xFFFF);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), 1);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(plcReadOne(bank, reg::kSetpoint + i), 0);
  EXPECT_EQ(plcReadOne(bank, reg::kCycleTimeMs), 0);
  // The old result, published late, is refused and changes nothing.
  const auto before = bank.snapshot();
  EXPECT_EQ(bank.publishResult(result), PublishOutcome::kStale);
  EXPECT_EQ(bank.snapshot(), before);
}

// A stopping daemon waits for this: only a PLC read that covers response_id counts as seen.
TEST(RegisterBank, AResultIsUnreadUntilAReadCoversResponseId) {
  RegisterBank bank;
  bank.publishState(CellState::kReady);
  EXPECT_FALSE(bank.resultUnread());
  plcWriteOne(bank, reg::kRequestId, 1);
  const auto request = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(request));
  CycleResult result;
  result.response_id = request.request_id;
  result.generation = request.generation;
  result.code = ResultCode::kTargetNotFound;
  ASSERT_EQ(bank.publishResult(result), PublishOutcome::kPublished);
  EXPECT_TRUE(bank.resultUnread());
  plcReadOne(bank, reg::kState);
  std::array<std::uint16_t, 5> tail{};
  ASSERT_EQ(bank.plcRead(reg::kResponseId + 1, 5, tail), ModbusException::kNone);
  EXPECT_TRUE(bank.resultUnread());  // neither read covered response_id
  std::array<std::uint16_t, 3> block{};
  ASSERT_EQ(bank.plcRead(reg::kResponseId, 3, block), ModbusException::kNone);
  EXPECT_FALSE(bank.resultUnread());
}

TEST(RegisterBank, ReusedRequestIdIsANewRequestAndStaysDistinguishable) {
  RegisterBank bank;
  plcWriteOne(bank, reg::kRequestId, 5);
  auto first = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(first));
  // PLC goes 5 -> 6 -> 5 while the cycle works on the first 5.
  plcWriteOne(bank, reg::kRequestId, 6);
  plcWriteOne(bank, reg::kRequestId, 5);
  EXPECT_EQ(bank.requestGeneration(), first.generation + 2);
  EXPECT_FALSE(bank.beginRequest(first));  // superseded
  CycleResult late;
  late.response_id = 5;
  late.generation = first.generation;
  late.code = ResultCode::kSuccess;
  EXPECT_EQ(bank.publishResult(late), PublishOutcome::kStale);
  EXPECT_NE(plcReadOne(bank, reg::kResponseId), 5);

  // Answer request 5 properly, then the PLC rewrites request_id to the answered id's value via
  // another value: response_id must never equal request_id with blank result registers.
  auto second = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(second));
  late.generation = second.generation;
  late.code = ResultCode::kTargetNotFound;
  EXPECT_EQ(bank.publishResult(late), PublishOutcome::kPublished);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), 5);
  plcWriteOne(bank, reg::kRequestId, 9);
  plcWriteOne(bank, reg::kRequestId, 5);
  EXPECT_NE(plcReadOne(bank, reg::kResponseId), 5);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 0xFFFF);
}

// What a request block write of one client looks like: command, job, pose and id in one FC16.
void plcWriteRequest(RegisterBank& bank, std::uint16_t command, std::uint16_t job,
                     std::uint16_t id) {
  std::array<std::uint16_t, reg::kRequestEnd - reg::kRequestBase> words{};
  words[0] = command;
  words[1] = job;
  words.back() = id;
  ASSERT_EQ(bank.plcWrite(reg::kRequestBase, words), ModbusException::kNone);
}

CycleResult answerTo(const PlcRequest& request, ResultCode code) {
  CycleResult result;
  result.response_id = request.request_id;
  result.generation = request.generation;
  result.command = request.command;
  result.job = request.job;
  result.code = code;
  return result;
}

TEST(RegisterBank, TheRequestIsTheBlockAsItWasWhenItsIdWasWritten) {
  RegisterBank bank;
  bank.publishState(CellState::kReady);
  // Client A starts request 7 for job 1; client B then writes job 2 with the same id before the
  // cell has woken up. The id did not change, so B started nothing, and A's request stays job 1.
  plcWriteRequest(bank, 1, 1, 7);
  plcWriteRequest(bank, 1, 2, 7);
  plcWriteOne(bank, reg::kCommand, 99);  // and a stray command write afterwards
  const PlcRequest request = bank.readRequest();
  EXPECT_EQ(request.request_id, 7);
  EXPECT_EQ(request.job, 1);
  EXPECT_EQ(request.command, 1);
  EXPECT_EQ(bank.requestGeneration(), 1u);
  ASSERT_TRUE(bank.beginRequest(request));
  ASSERT_EQ(bank.publishResult(answerTo(request, ResultCode::kSuccess)),
            PublishOutcome::kPublished);
  EXPECT_EQ(plcReadOne(bank, reg::kResultJob), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCommand), 1);
  // The registers themselves show the last writes (they are the PLC's).
  EXPECT_EQ(plcReadOne(bank, reg::kJob), 2);
}

TEST(RegisterBank, RequestIdZeroStartsNothingAndCancelsNothing) {
  RegisterBank bank;
  bank.publishState(CellState::kReady);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), kNoRequest);  // no answer yet
  EXPECT_EQ(plcReadOne(bank, reg::kActiveRequestId), kNoRequest);
  // A pulse-style trigger: 1, back to 0 while the cycle runs, then 1 again after the answer.
  plcWriteRequest(bank, 1, 3, 1);
  const PlcRequest first = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(first));
  plcWriteOne(bank, reg::kRequestId, 0);
  EXPECT_EQ(bank.requestGeneration(), first.generation);
  EXPECT_EQ(bank.readRequest().request_id, 1);
  ASSERT_EQ(bank.publishResult(answerTo(first, ResultCode::kTargetNotFound)),
            PublishOutcome::kPublished);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 4);
  // Reset after the answer: the answer stays readable, no second request starts.
  plcWriteOne(bank, reg::kRequestId, 0);
  EXPECT_EQ(bank.requestGeneration(), first.generation);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 4);
  // The same trigger value again is a new request, and the old answer is not mistaken for it.
  plcWriteOne(bank, reg::kRequestId, 1);
  EXPECT_EQ(bank.requestGeneration(), first.generation + 1);
  EXPECT_NE(plcReadOne(bank, reg::kResponseId), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 0xFFFF);
  // An answer can never be published for id 0.
  PlcRequest zero = bank.readRequest();
  zero.request_id = kNoRequest;
  EXPECT_EQ(bank.publishResult(answerTo(zero, ResultCode::kSuccess)), PublishOutcome::kStale);
}

TEST(RegisterBank, EveryAnswerShowsItsRequestAsTheActiveOne) {
  RegisterBank bank;
  bank.publishState(CellState::kFault, ResultCode::kCameraFault);
  for (std::uint16_t id = 1; id <= 3; ++id) {
    plcWriteRequest(bank, 1, 1, id);
    // In camera fault the cell answers at once, without beginning a cycle.
    ASSERT_EQ(bank.publishResult(answerTo(bank.readRequest(), ResultCode::kCameraFault),
                                 CellState::kFault),
              PublishOutcome::kPublished);
    EXPECT_EQ(plcReadOne(bank, reg::kActiveRequestId), id);
    EXPECT_EQ(plcReadOne(bank, reg::kResponseId), id);
  }
}

TEST(RegisterBank, UnencodableSetpointIsNeverPublishedAsSuccess) {
  RegisterMapOptions o;
  o.encoding = ValueEncoding::kScaledInt32;
  RegisterBank bank(o);
  plcWriteOne(bank, reg::kRequestId, 1);
  const auto request = bank.readRequest();
  ASSERT_TRUE(bank.beginRequest(request));
  CycleResult result;
  result.response_id = 1;
  result.code = ResultCode::kSuccess;
  result.base_T_flange = geometry::fromXyzMmRpyDeg({5e6 /* 5 km */, 0, 0, 0, 0, 0});
  EXPECT_EQ(bank.publishResult(result), PublishOutcome::kEncodingFailed);
  EXPECT_EQ(plcReadOne(bank, reg::kResponseId), 1);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode),
            static_cast<std::uint16_t>(ResultCode::kInternalError));
  EXPECT_EQ(plcReadOne(bank, reg::kSetpoint), 0);
  EXPECT_EQ(plcReadOne(bank, reg::kSetpoint + 1), 0);
}

TEST(RegisterBank, FailureResultsCarryZeroSetpoints) {
  RegisterBank bank;
  plcWriteOne(bank, reg::kRequestId, 1);
  CycleResult result;
  result.response_id = 1;
  result.code = ResultCode::kOutsideWorkspace;
  result.base_T_flange = geometry::fromXyzMmRpyDeg({100, 200, 300, 0, 0, 0});
  EXPECT_EQ(bank.publishResult(result), PublishOutcome::kPublished);
  EXPECT_EQ(plcReadOne(bank, reg::kResultCode), 7);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(plcReadOne(bank, reg::kSetpoint + i), 0);
}

TEST(RegisterBank, WaitForRequestWakesOnTheEdgeOnly) {
  RegisterBank bank;
  EXPECT_FALSE(bank.waitForRequest(0, milliseconds(20)));  // nothing happened
  plcWriteOne(bank, reg::kRequestId, 0);                   // same value: no edge
  EXPECT_EQ(bank.requestGeneration(), 0u);
  std::thread plc([&] {
    std::this_thread::sleep_for(milliseconds(30));
    plcWriteOne(bank, reg::kJob, 3);
    plcWriteOne(bank, reg::kRequestId, 1);
  });
  const auto start = std::chrono::steady_clock::now();
  const auto request = bank.waitForRequest(0, milliseconds(5000));
  plc.join();
  ASSERT_TRUE(request);
  EXPECT_LT(std::chrono::steady_clock::now() - start, milliseconds(2000));
  EXPECT_EQ(request->request_id, 1);
  EXPECT_EQ(request->job, 3);
  EXPECT_EQ(request->generation, 1u);
  // Already-seen generation with a change pending returns at once.
  EXPECT_TRUE(bank.waitForRequest(0, milliseconds(0)));

  std::thread stopper([&] {
    std::this_thread::sleep_for(milliseconds(30));
    bank.wakeWaiters();
  });
  EXPECT_FALSE(bank.waitForRequest(1, milliseconds(5000)));
  stopper.join();
}

// Readers hammer block reads of the result area while a writer runs request/publish cycles.
// Every published result carries its id in every register, so a torn read is visible.
TEST(RegisterBank, BlockReadsSeeOneResultAtATime) {
  RegisterBank bank;
  constexpr int kResults = 2000;
  std::atomic<bool> done{false};
  std::atomic<long> reads{0}, torn{0}, complete{0}, pending_seen{0};
  auto reader = [&] {
    std::array<std::uint16_t, reg::kResultEnd - reg::kResultBase> r{};
    while (!done.load()) {
      ASSERT_EQ(bank.plcRead(reg::kResultBase, r.size(), r), ModbusException::kNone);
      ++reads;
      const std::uint16_t id = r[0];
      const bool pending = r[1] == 0xFFFF;
      const auto value = [&](int i) {
        const int o = reg::kSetpoint - reg::kResultBase + 2 * i;
        return decodeFloat32({r[o], r[o + 1]}, WordOrder::kAbcd);
      };
      bool ok = true;
      if (pending) {
        ++pending_seen;
        for (std::size_t i = 2; i < r.size(); ++i) ok = ok && r[i] == 0;
      } else {
        ++complete;
        ok = r[1] == 0 && r[2] == id && r[3] == id &&
             r[reg::kCycleTimeMs - reg::kResultBase] == id && value(0) == id &&
             value(1) == -static_cast<float>(id) && value(2) == 2.0f * id;
      }
      if (!ok) ++torn;
    }
  };
  std::vector<std::thread> readers;
  for (int i = 0; i < 2; ++i) readers.emplace_back(reader);
  // Run until the readers have seen plenty of both pending and complete results (bounded).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (int id = 1; id <= kResults || complete.load() < 100 || pending_seen.load() < 20; ++id) {
    if (std::chrono::steady_clock::now() > deadline) break;
    plcWriteOne(bank, reg::kRequestId, static_cast<std::uint16_t>(id));
    const auto request = bank.readRequest();
    ASSERT_TRUE(bank.beginRequest(request));
    // Now and then linger in the pending and the complete state, as a real cycle does, so that
    // readers check both.
    const bool linger = id % 16 == 0;
    if (linger) std::this_thread::sleep_for(std::chrono::microseconds(200));
    CycleResult result;
    result.response_id = request.request_id;
    result.generation = request.generation;
    result.code = ResultCode::kSuccess;
    result.command = request.request_id;
    result.job = request.request_id;
    result.cycle_time_ms = request.request_id;
    result.base_T_flange = geometry::makeTransform(
        geometry::Matrix3::Identity(),
        {double(request.request_id), -double(request.request_id), 2.0 * request.request_id});
    ASSERT_EQ(bank.publishResult(result), PublishOutcome::kPublished);
    if (linger) std::this_thread::sleep_for(std::chrono::microseconds(200));  // and complete
  }
  done = true;
  for (auto& t : readers) t.join();
  EXPECT_EQ(torn.load(), 0) << "of " << reads.load() << " reads";
  EXPECT_GE(complete.load(), 100);
  EXPECT_GT(pending_seen.load(), 0);  // invalidated snapshots were checked too
}

}  // namespace
}  // namespace pickcell::cell
