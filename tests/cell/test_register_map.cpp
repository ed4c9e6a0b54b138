#include "cell/register_map.hpp"

#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include "io/errors.hpp"

namespace pickcell::cell {
namespace {

const RegisterInfo& find(const std::vector<RegisterInfo>& map, const std::string& name) {
  for (const auto& r : map) {
    if (r.name == name) return r;
  }
  throw std::runtime_error("no register " + name);
}

// Splits one CSV line honouring quotes.
std::vector<std::string> csvSplit(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
      fields.back() += '"';
      ++i;
    } else if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      fields.emplace_back();
    } else {
      fields.back() += c;
    }
  }
  return fields;
}

TEST(RegisterMap, FixedAddressesAndCodes) {
  const auto map = registerMap({});
  EXPECT_EQ(find(map, "map_version").address, 0);
  EXPECT_EQ(find(map, "heartbeat").address, reg::kHeartbeat);
  EXPECT_EQ(find(map, "state").address, 2);
  EXPECT_EQ(find(map, "response_id").address, 100);
  EXPECT_EQ(find(map, "result_code").address, 101);
  EXPECT_EQ(find(map, "setpoint_x").address, 104);
  EXPECT_EQ(find(map, "setpoint_yaw").address, 114);
  EXPECT_EQ(find(map, "setpoint_yaw").count, 2);
  EXPECT_EQ(find(map, "cycle_time_ms").address, reg::kCycleTimeMs);
  EXPECT_EQ(find(map, "command").address, 200);
  EXPECT_EQ(find(map, "robot_x").address, 202);
  EXPECT_EQ(find(map, "robot_yaw").address, 212);
  EXPECT_EQ(find(map, "request_id").address, 214);
  EXPECT_EQ(find(map, "request_id").access, Access::kReadWrite);
  EXPECT_EQ(find(map, "response_id").access, Access::kRead);
  // Codes outside tools rely on.
  EXPECT_EQ(static_cast<int>(CellState::kBooting), 0);
  EXPECT_EQ(static_cast<int>(CellState::kReady), 1);
  EXPECT_EQ(static_cast<int>(CellState::kBusy), 2);
  EXPECT_EQ(static_cast<int>(CellState::kFault), 3);
  EXPECT_EQ(static_cast<int>(ResultCode::kSuccess), 0);
  EXPECT_EQ(static_cast<int>(Command::kLocateAndPick), 1);
}

TEST(RegisterMap, RegistersDoNotOverlapAndStayInsideTheirBlocks) {
  for (auto convention :
       {geometry::PoseConvention::kXyzMmRpyDeg, geometry::PoseConvention::kXyzMRotvecRad}) {
    RegisterMapOptions options;
    options.pose_convention = convention;
    const auto map = registerMap(options);
    std::set<int> used;
    std::set<std::string> names;
    for (const auto& r : map) {
      EXPECT_TRUE(names.insert(r.name).second) << r.name;
      EXPECT_EQ(r.count, r.type == RegisterType::kReal32 ? 2 : 1) << r.name;
      for (int a = r.address; a < r.address + r.count; ++a) {
        EXPECT_TRUE(used.insert(a).second) << "overlap at " << a;
        const bool status = a >= reg::kStatusBase && a < reg::kStatusEnd;
        const bool result = a >= reg::kResultBase && a < reg::kResultEnd;
        const bool request = a >= reg::kRequestBase && a < reg::kRequestEnd;
        const bool commission = a >= reg::kCommissionBase && a < reg::kCommissionEnd;
        EXPECT_TRUE(status || result || request || commission) << r.name;
        EXPECT_EQ(r.access == Access::kReadWrite, request) << r.name;
      }
    }
    // Blocks are contiguous: one FC03 reads a whole block.
    const int total = (reg::kStatusEnd - reg::kStatusBase) + (reg::kResultEnd - reg::kResultBase) +
                      (reg::kRequestEnd - reg::kRequestBase) +
                      (reg::kCommissionEnd - reg::kCommissionBase);
    EXPECT_EQ(static_cast<int>(used.size()), total);
  }
}

TEST(RegisterMap, PoseRegisterNamesAndUnitsFollowTheConvention) {
  RegisterMapOptions options;
  options.pose_convention = geometry::PoseConvention::kXyzMRotvecRad;
  const auto map = registerMap(options);
  EXPECT_EQ(find(map, "setpoint_rx").address, 110);
  EXPECT_EQ(find(map, "setpoint_rx").unit, "rad");
  EXPECT_EQ(find(map, "robot_z").unit, "m");
  EXPECT_DOUBLE_EQ(find(map, "robot_z").scaled_step, 1e-6);
  EXPECT_DOUBLE_EQ(find(registerMap({}), "robot_roll").scaled_step, 1e-3);
}

TEST(RegisterMap, ConventionsWithoutSixValuesAreRefused) {
  RegisterMapOptions options;
  options.pose_convention = geometry::PoseConvention::kXyzMmQuatWxyz;
  try {
    registerMap(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "modbus.pose_convention");
    EXPECT_NE(std::string(e.what()).find("xyz_mm_quat_wxyz"), std::string::npos);
  }
  options = {};
  options.heartbeat_period_ms = 0;
  EXPECT_THROW(validate(options), InputError);
}

TEST(RegisterMap, CsvHasOneRowPerRegisterWithSevenFields) {
  RegisterMapOptions options;
  options.encoding = ValueEncoding::kScaledInt32;
  options.word_order = WordOrder::kCdab;
  std::ostringstream out;
  writeRegisterMap(out, RegisterFormat::kCsv, options);
  std::istringstream in(out.str());
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "name,address,count,type,access,unit,description");
  std::size_t rows = 0;
  bool saw_setpoint = false;
  while (std::getline(in, line)) {
    const auto f = csvSplit(line);
    ASSERT_EQ(f.size(), 7u) << line;
    if (f[0] == "setpoint_z") {
      saw_setpoint = true;
      EXPECT_EQ(f[1], "108");
      EXPECT_EQ(f[3], "int32 CDAB");
      EXPECT_EQ(f[5], "0.001 mm");
    }
    ++rows;
  }
  EXPECT_TRUE(saw_setpoint);
  EXPECT_EQ(rows, registerMap(options).size());
}

TEST(RegisterMap, MarkdownTableHasHeaderSeparatorAndRows) {
  std::ostringstream out;
  writeRegisterMap(out, RegisterFormat::kMarkdown, {});
  std::istringstream in(out.str());
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  ASSERT_EQ(lines.size(), registerMap({}).size() + 2);
  EXPECT_EQ(lines[0], "| name | address | count | type | access | unit | description |");
  EXPECT_EQ(lines[1], "| --- | --- | --- | --- | --- | --- | --- |");
  EXPECT_EQ(lines[2].rfind("| map_version | 0 | 1 | uint16 | R |", 0), 0u) << lines[2];
  EXPECT_NE(out.str().find("| setpoint_x | 104 | 2 | float32 ABCD | R | mm |"), std::string::npos);
  EXPECT_EQ(parseRegisterFormat("md"), RegisterFormat::kMarkdown);
  EXPECT_EQ(parseRegisterFormat("csv"), RegisterFormat::kCsv);
  EXPECT_FALSE(parseRegisterFormat("xml"));
}

TEST(RegisterMap, ResultCodesAreUniqueAndDescribed) {
  std::set<std::string> names;
  for (auto code : allResultCodes()) {
    EXPECT_TRUE(names.insert(std::string(resultCodeName(code))).second);
    EXPECT_FALSE(resultCodeDescription(code).empty());
  }
  EXPECT_EQ(resultCodeName(ResultCode::kSuccess), "success");
  EXPECT_EQ(allResultCodes().back(), ResultCode::kPending);
  std::ostringstream out;
  writeResultCodes(out, RegisterFormat::kCsv);
  EXPECT_NE(out.str().find("\n65535,pending,"), std::string::npos);
  EXPECT_NE(out.str().find("\n0,success,"), std::string::npos);
}

// Map version 3: accept_override is command 9 and the only override; accept and job say so.
TEST(RegisterMap, Version3HasAcceptOverrideAndJobOverridesNothing) {
  EXPECT_EQ(kRegisterMapVersion, 3);
  EXPECT_EQ(static_cast<int>(Command::kAcceptOverride), 9);
  EXPECT_EQ(commandName(Command::kAcceptOverride), "accept_override");
  EXPECT_EQ(allCommands().back(), Command::kAcceptOverride);
  EXPECT_EQ(knownCommand(9), Command::kAcceptOverride);
  EXPECT_EQ(knownCommand(4), Command::kAccept);
  EXPECT_FALSE(knownCommand(0).has_value());
  EXPECT_FALSE(knownCommand(10).has_value());
  std::ostringstream codes;
  writeCommandCodes(codes, RegisterFormat::kMarkdown);
  EXPECT_NE(codes.str().find("| 9 | accept_override | Accept even though calib_verdict is not ok"),
            std::string::npos)
      << codes.str();
  EXPECT_EQ(codes.str().find("job = 1"), std::string::npos) << codes.str();
  const auto map = registerMap({});
  EXPECT_NE(find(map, "map_version").description.find("(3)"), std::string::npos);
  EXPECT_EQ(find(map, "job").description.find("accept"), std::string::npos);
  EXPECT_NE(find(map, "command").description.find("2 to 9"), std::string::npos);
  EXPECT_EQ(resultCodeDescription(ResultCode::kVerdictNotOk).find("job"), std::string::npos);
  EXPECT_NE(resultCodeDescription(ResultCode::kVerdictNotOk).find("accept_override"),
            std::string::npos);
}

// fault_code gives a reason in fault only: booting has none (the controller publishes 0).
TEST(RegisterMap, FaultCodeIsDescribedAsZeroWhileBooting) {
  const auto map = registerMap({});
  const std::string& text = find(map, "fault_code").description;
  EXPECT_EQ(text.find("fault or booting"), std::string::npos) << text;
  EXPECT_NE(text.find("also while booting"), std::string::npos) << text;
}

// check_error_* have a defined "no value" that no distance or angle can be.
TEST(RegisterMap, ChecksAndSolveResultsSayWhatTheyReadWithoutAValue) {
  EXPECT_LT(kNoCheckValue, 0.0);
  const auto map = registerMap({});
  for (const char* name : {"check_error_mm", "check_error_deg"}) {
    EXPECT_NE(find(map, name).description.find("-1 when the last check_pose failed"),
              std::string::npos)
        << name;
  }
  EXPECT_NE(find(map, "drift_warning").description.find("0 after a check_pose that failed"),
            std::string::npos);
  EXPECT_NE(find(map, "calib_verdict").description.find("or one is running"), std::string::npos);
}

}  // namespace
}  // namespace pickcell::cell
