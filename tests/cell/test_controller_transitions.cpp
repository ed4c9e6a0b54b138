// CellController's transition function over every (state, event) pair: the table below is the
// specification. The enums are enumerated through their names, so a new state or event without a
// row here fails the suite (and a new enumerator without a name does not compile: -Wswitch).
#include <gtest/gtest.h>

#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "cell/controller_transitions.hpp"

namespace pickcell::cell {
namespace {

using S = ControllerState;
using E = ControllerEvent;
using A = ControllerAction;

struct Row {
  S state;
  E event;
  S next;
  ActionSet actions;
};

// Actions that report their outcome as the next event.
const std::vector<A> kEventActions = {A::kBeginRequest, A::kRunCycle, A::kBootProbe,
                                      A::kProbeCamera};

const ActionSet kNone{};
const ActionSet kEnter{A::kPublishState, A::kReportStatus};
const ActionSet kTick{A::kTickHeartbeat};
const ActionSet kWatchdog{A::kNotifyWatchdog};

// clang-format off
const std::vector<Row> kTable = {
    {S::kBooting, E::kStart,              S::kBooting,       kEnter},
    {S::kBooting, E::kBootDone,           S::kBooting,       {A::kBootProbe}},
    {S::kBooting, E::kCalibrationMissing, S::kNoCalibration, kEnter},
    {S::kBooting, E::kProbeOk,            S::kReady,         kEnter},
    {S::kBooting, E::kProbeFailed,        S::kCameraFault,
     {A::kPublishState, A::kScheduleProbe, A::kReportStatus}},
    {S::kBooting, E::kProbeDue,           S::kBooting,       kNone},
    {S::kBooting, E::kRequestArrived,     S::kBooting,       kNone},  // pending until ready
    {S::kBooting, E::kRequestAccepted,    S::kBooting,       kNone},
    {S::kBooting, E::kCycleSucceeded,     S::kBooting,       kNone},
    {S::kBooting, E::kCycleFailed,        S::kBooting,       kNone},
    {S::kBooting, E::kCycleDoneUncalibrated, S::kBooting, kNone},
    {S::kBooting, E::kCameraLost,         S::kBooting,       kNone},
    {S::kBooting, E::kHeartbeatDue,       S::kBooting,       kTick},
    {S::kBooting, E::kWatchdogDue,        S::kBooting,       kWatchdog},
    {S::kBooting, E::kShutdown,           S::kStopped,       kNone},

    {S::kReady, E::kStart,                S::kReady,         kNone},
    {S::kReady, E::kBootDone,             S::kReady,         kNone},
    {S::kReady, E::kCalibrationMissing,   S::kReady,         kNone},
    {S::kReady, E::kProbeOk,              S::kReady,         kNone},
    {S::kReady, E::kProbeFailed,          S::kReady,         kNone},
    {S::kReady, E::kProbeDue,             S::kReady,         kNone},
    {S::kReady, E::kRequestArrived,       S::kReady,         {A::kBeginRequest}},
    {S::kReady, E::kRequestAccepted,      S::kBusy,          {A::kRunCycle}},
    {S::kReady, E::kCycleSucceeded,       S::kReady,         kNone},
    {S::kReady, E::kCycleFailed,          S::kReady,         kNone},
    {S::kReady, E::kCycleDoneUncalibrated, S::kReady, kNone},
    {S::kReady, E::kCameraLost,           S::kReady,         kNone},
    {S::kReady, E::kHeartbeatDue,         S::kReady,         kTick},
    {S::kReady, E::kWatchdogDue,          S::kReady,         kWatchdog},
    {S::kReady, E::kShutdown,             S::kStopped,       kNone},

    {S::kBusy, E::kStart,                 S::kBusy,          kNone},
    {S::kBusy, E::kBootDone,              S::kBusy,          kNone},
    {S::kBusy, E::kCalibrationMissing,    S::kBusy,          kNone},
    {S::kBusy, E::kProbeOk,               S::kBusy,          kNone},
    {S::kBusy, E::kProbeFailed,           S::kBusy,          kNone},
    {S::kBusy, E::kProbeDue,              S::kBusy,          kNone},
    {S::kBusy, E::kRequestArrived,        S::kBusy,          kNone},  // kBusy when the cycle ends
    {S::kBusy, E::kRequestAccepted,       S::kBusy,          kNone},
    {S::kBusy, E::kCycleSucceeded,        S::kReady,
     {A::kPublishResult, A::kAnswerBusy, A::kReportStatus}},
    {S::kBusy, E::kCycleFailed,           S::kReady,
     {A::kPublishResult, A::kAnswerBusy, A::kReportStatus}},
    {S::kBusy, E::kCycleDoneUncalibrated, S::kNoCalibration,
     {A::kPublishResult, A::kAnswerBusy, A::kReportStatus}},
    {S::kBusy, E::kCameraLost,            S::kCameraFault,
     {A::kPublishFaultCode, A::kPublishResult, A::kAnswerBusy, A::kPublishState,
      A::kScheduleProbe, A::kReportStatus}},
    {S::kBusy, E::kHeartbeatDue,          S::kBusy,          kTick},
    {S::kBusy, E::kWatchdogDue,           S::kBusy,          kWatchdog},
    {S::kBusy, E::kShutdown,              S::kBusy,          kNone},  // the cycle finishes first

    {S::kCameraFault, E::kStart,              S::kCameraFault, kNone},
    {S::kCameraFault, E::kBootDone,           S::kCameraFault, kNone},
    {S::kCameraFault, E::kCalibrationMissing, S::kNoCalibration, kEnter},
    {S::kCameraFault, E::kProbeOk,            S::kReady,       kEnter},
    {S::kCameraFault, E::kProbeFailed,        S::kCameraFault, {A::kScheduleProbe}},
    {S::kCameraFault, E::kProbeDue,           S::kCameraFault, {A::kProbeCamera}},
    {S::kCameraFault, E::kRequestArrived,     S::kCameraFault, {A::kAnswerCameraFault}},
    {S::kCameraFault, E::kRequestAccepted,    S::kCameraFault, kNone},
    {S::kCameraFault, E::kCycleSucceeded,     S::kCameraFault, kNone},
    {S::kCameraFault, E::kCycleFailed,        S::kCameraFault, kNone},
    {S::kCameraFault, E::kCycleDoneUncalibrated, S::kCameraFault, kNone},
    {S::kCameraFault, E::kCameraLost,         S::kCameraFault, kNone},
    {S::kCameraFault, E::kHeartbeatDue,       S::kCameraFault, kTick},
    {S::kCameraFault, E::kWatchdogDue,        S::kCameraFault, kWatchdog},
    {S::kCameraFault, E::kShutdown,           S::kStopped,     kNone},

    {S::kNoCalibration, E::kStart,              S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kBootDone,           S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kCalibrationMissing, S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kProbeOk,            S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kProbeFailed,        S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kProbeDue,           S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kRequestArrived,     S::kNoCalibration, {A::kBeginRequest}},
    {S::kNoCalibration, E::kRequestAccepted,    S::kBusy,          {A::kRunCycle}},
    {S::kNoCalibration, E::kCycleSucceeded,     S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kCycleFailed,        S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kCycleDoneUncalibrated, S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kCameraLost,         S::kNoCalibration, kNone},
    {S::kNoCalibration, E::kHeartbeatDue,       S::kNoCalibration, kTick},
    {S::kNoCalibration, E::kWatchdogDue,        S::kNoCalibration, kWatchdog},
    {S::kNoCalibration, E::kShutdown,           S::kStopped,       kNone},

    {S::kStopped, E::kStart,              S::kStopped, kNone},
    {S::kStopped, E::kBootDone,           S::kStopped, kNone},
    {S::kStopped, E::kCalibrationMissing, S::kStopped, kNone},
    {S::kStopped, E::kProbeOk,            S::kStopped, kNone},
    {S::kStopped, E::kProbeFailed,        S::kStopped, kNone},
    {S::kStopped, E::kProbeDue,           S::kStopped, kNone},
    {S::kStopped, E::kRequestArrived,     S::kStopped, kNone},
    {S::kStopped, E::kRequestAccepted,    S::kStopped, kNone},
    {S::kStopped, E::kCycleSucceeded,     S::kStopped, kNone},
    {S::kStopped, E::kCycleFailed,        S::kStopped, kNone},
    {S::kStopped, E::kCycleDoneUncalibrated, S::kStopped, kNone},
    {S::kStopped, E::kCameraLost,         S::kStopped, kNone},
    {S::kStopped, E::kHeartbeatDue,       S::kStopped, kNone},
    {S::kStopped, E::kWatchdogDue,        S::kStopped, kNone},
    {S::kStopped, E::kShutdown,           S::kStopped, kNone},
};
// clang-format on

// Every value of an 8-bit enum that has a name, i.e. every enumerator.
template <typename Enum>
std::vector<Enum> allValues() {
  std::vector<Enum> values;
  for (int i = 0; i < 256; ++i) {
    const auto value = static_cast<Enum>(i);
    if (!toString(value).empty()) values.push_back(value);
  }
  return values;
}

std::string pairName(S state, E event) {
  return std::string(toString(state)) + " + " + std::string(toString(event));
}

TEST(ControllerTransitions, EveryStateAndEventHasExactlyOneExpectation) {
  const auto states = allValues<S>();
  const auto events = allValues<E>();
  EXPECT_EQ(states.size(), 6u);
  EXPECT_EQ(events.size(), 15u);
  std::map<std::pair<S, E>, int> rows;
  for (const Row& row : kTable) ++rows[{row.state, row.event}];
  for (const S state : states) {
    for (const E event : events) {
      EXPECT_EQ(rows[std::make_pair(state, event)], 1) << pairName(state, event) << ": rows";
    }
  }
  EXPECT_EQ(kTable.size(), states.size() * events.size());
}

TEST(ControllerTransitions, NextMatchesTheTable) {
  for (const Row& row : kTable) {
    const Transition t = next(row.state, row.event);
    EXPECT_EQ(t.next, row.next) << pairName(row.state, row.event) << " -> " << toString(t.next)
                                << ", expected " << toString(row.next);
    EXPECT_EQ(t.actions, row.actions)
        << pairName(row.state, row.event) << ": " << toString(t.actions) << ", expected "
        << toString(row.actions);
  }
}

TEST(ControllerTransitions, AtMostOneActionReportsTheNextEvent) {
  for (const S state : allValues<S>()) {
    for (const E event : allValues<E>()) {
      int reporting = 0;
      for (const A action : kEventActions) reporting += next(state, event).actions.has(action);
      EXPECT_LE(reporting, 1) << pairName(state, event);
    }
  }
}

TEST(ControllerTransitions, HeartbeatEventsNeverChangeTheState) {
  // They come from the heartbeat thread, which must not move the cycle thread's state.
  for (const S state : allValues<S>()) {
    for (const E event : {E::kHeartbeatDue, E::kWatchdogDue}) {
      const Transition t = next(state, event);
      EXPECT_EQ(t.next, state) << pairName(state, event);
      const ActionSet only = event == E::kHeartbeatDue ? kTick : kWatchdog;
      EXPECT_TRUE(t.actions == only || t.actions.empty()) << pairName(state, event);
    }
  }
}

TEST(ControllerTransitions, EveryStateIsReachableFromBootingAndStoppedIsFinal) {
  std::set<S> reached{S::kBooting};
  std::vector<S> todo{S::kBooting};
  while (!todo.empty()) {
    const S state = todo.back();
    todo.pop_back();
    for (const E event : allValues<E>()) {
      if (reached.insert(next(state, event).next).second) todo.push_back(next(state, event).next);
    }
  }
  EXPECT_EQ(reached.size(), allValues<S>().size());
  for (const E event : allValues<E>()) EXPECT_EQ(next(S::kStopped, event).next, S::kStopped);
}

TEST(ControllerTransitions, PublishedStateOfEveryState) {
  const std::map<S, std::pair<CellState, ResultCode>> expected = {
      {S::kBooting, {CellState::kBooting, ResultCode::kSuccess}},
      {S::kReady, {CellState::kReady, ResultCode::kSuccess}},
      {S::kBusy, {CellState::kBusy, ResultCode::kSuccess}},
      {S::kCameraFault, {CellState::kFault, ResultCode::kCameraFault}},
      {S::kNoCalibration, {CellState::kFault, ResultCode::kCalibrationMissing}},
  };
  for (const S state : allValues<S>()) {
    const auto published = publishedState(state);
    const auto it = expected.find(state);
    if (it == expected.end()) {
      EXPECT_EQ(state, S::kStopped) << toString(state) << " has no expectation";
      EXPECT_FALSE(published) << "stopped keeps the last registers";
      continue;
    }
    ASSERT_TRUE(published) << toString(state);
    EXPECT_EQ(published->state, it->second.first) << toString(state);
    EXPECT_EQ(published->fault_code, it->second.second) << toString(state);
  }
}

TEST(ControllerTransitions, ActionSetsAndNames) {
  const auto actions = allValues<A>();
  EXPECT_EQ(actions.size(), 13u);
  std::set<std::string_view> names;
  for (const A action : actions) {
    EXPECT_TRUE(names.insert(toString(action)).second) << toString(action);
    EXPECT_TRUE(ActionSet{action}.has(action));
    EXPECT_EQ(toString(ActionSet{action}), toString(action));
  }
  EXPECT_EQ(toString(kNone), "-");
  EXPECT_EQ(toString(ActionSet{A::kReportStatus, A::kPublishState}), "publish_state+report_status");
  EXPECT_TRUE(kNone.empty());
  EXPECT_FALSE(kEnter.has(A::kRunCycle));
}

}  // namespace
}  // namespace pickcell::cell
