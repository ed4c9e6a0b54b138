// What the dataset's messages suggest: a length-unit hint for every pose_format names only a
// pose_format with the same columns (or says to convert), a key given twice in dataset.yaml is
// refused, and a failed solve names the file and key to check.
#include <cstdio>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "calibration/dataset.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::calibration {
namespace {

using geometry::PoseConvention;
using pickcell::testing::TempDir;

bool isMm(PoseConvention c) {
  return c == PoseConvention::kXyzMmRpyDeg || c == PoseConvention::kXyzMmQuatWxyz ||
         c == PoseConvention::kMatrix;
}

std::set<std::string> columnSet(PoseConvention c) {
  const auto names = geometry::columnNames(c);
  return {names.begin(), names.end()};
}

// poses.csv for `c` with two poses whose translations are in the other unit (metres written
// where mm are expected, or mm where metres are), and the message it is refused with.
std::string unitSlipMessage(PoseConvention c) {
  std::string text = "image";
  for (const auto& name : geometry::columnNames(c)) text += "," + name;
  text += "\n";
  for (int i = 0; i < 2; ++i) {
    // As numbers: 0.5, 0.1, 0.3 (metres) in an mm format; 500, 100, 300 (mm) in a metre one.
    const double f = isMm(c) ? 1.0 : 1000.0 * 1000.0;
    const geometry::Transform pose =
        geometry::fromXyzMmRpyDeg({0.5 * f, (0.1 + 0.1 * i) * f, 0.3 * f, 180, 10.0 * i, 0});
    text += "img" + std::to_string(i) + ".png";
    for (const double v : geometry::toValues(c, pose)) {
      char number[32];
      std::snprintf(number, sizeof number, ",%.12g", v);
      text += number;
    }
    text += "\n";
  }
  try {
    parsePosesCsv(text, "poses.csv", c, "d");
  } catch (const InputError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(DatasetUnitHints, EverySuggestedPoseFormatReadsTheSameColumns) {
  for (const PoseConvention c : geometry::allPoseConventions()) {
    const std::string name(geometry::conventionName(c));
    const std::string message = unitSlipMessage(c);
    ASSERT_NE(message.find(isMm(c) ? "look like metres given as millimetres"
                                   : "look like millimetres given as metres"),
              std::string::npos)
        << name << ": " << message;
    const std::string set = "set 'pose_format: ";
    const std::size_t at = message.find(set);
    if (at == std::string::npos) {
      EXPECT_NE(message.find(isMm(c) ? "multiply them by 1000" : "divide them by 1000"),
                std::string::npos)
          << name << ": " << message;
      continue;
    }
    const std::size_t begin = at + set.size();
    const auto suggested =
        geometry::parsePoseConvention(message.substr(begin, message.find('\'', begin) - begin));
    ASSERT_TRUE(suggested.has_value()) << message;
    EXPECT_EQ(columnSet(*suggested), columnSet(c)) << name << ": " << message;
    EXPECT_NE(isMm(*suggested), isMm(c)) << name << ": " << message;
  }
}

TEST(DatasetUnitHints, FormatsWithoutATwinSayHowToConvert) {
  EXPECT_NE(unitSlipMessage(PoseConvention::kXyzMThetau)
                .find("but pose_format xyz_m_thetau expects metres; divide them by 1000: no "
                      "pose_format reads tux, tuy, tuz with translations in mm"),
            std::string::npos)
      << unitSlipMessage(PoseConvention::kXyzMThetau);
  EXPECT_NE(unitSlipMessage(PoseConvention::kXyzMRotvecRad)
                .find("divide them by 1000: no pose_format reads rx, ry, rz with translations "
                      "in mm"),
            std::string::npos);
  EXPECT_NE(unitSlipMessage(PoseConvention::kXyzMmRpyDeg)
                .find("but pose_format xyz_mm_rpy_deg expects mm; multiply them by 1000: no "
                      "pose_format reads roll, pitch, yaw with translations in metres"),
            std::string::npos)
      << unitSlipMessage(PoseConvention::kXyzMmRpyDeg);
  // Beyond 1 km, the value limit says the same.
  try {
    parsePosesCsv("image,tx,ty,tz,tux,tuy,tuz\na,500,0,3000,0,0,0\n", "poses.csv",
                  PoseConvention::kXyzMThetau, "d");
    ADD_FAILURE() << "3000 m accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "poses.csv:2: key 'tz': is '3000', expected |tz| <= 1000 m (1 km; for values in mm, "
              "divide them by 1000: no pose_format reads tux, tuy, tuz with translations in mm)");
  }
}

// A dataset directory with dataset.yaml holding `settings`.
void writeDataset(const TempDir& dir, const std::string& settings) {
  dir.write("target.yaml", "type: chessboard\nrows: 6\ncols: 9\nspacing_mm: 20\n");
  dir.write("poses.csv", "image,x,y,z,roll,pitch,yaw\na.png,500,0,300,180,0,0\n");
  if (!settings.empty()) dir.write("dataset.yaml", settings);
}

TEST(DatasetSettings, AKeyGivenTwiceIsRefused) {
  TempDir dir;
  writeDataset(dir, "mount: eye_to_hand\npose_format: xyz_mm_rpy_deg\nmount: eye_in_hand\n");
  try {
    loadDataset(dir.path());
    ADD_FAILURE() << "mount twice accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), (dir / "dataset.yaml").string() +
                                         ":3: key 'mount': is given twice (first at line 1), "
                                         "expected each key once");
  }
}

TEST(DatasetSettings, ALongWrongValueIsEchoedShort) {
  TempDir dir;
  writeDataset(dir, "mount: " + std::string(300, 'e') + "\n");
  try {
    loadDataset(dir.path());
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is '" + std::string(40, 'e') +
                                         "...' (300 bytes), expected eye_to_hand or eye_in_hand"),
              std::string::npos)
        << e.what();
  }
}

TEST(SolverFailureHint, NamesThePosesFileAndTheMount) {
  TempDir dir;
  writeDataset(dir, "mount: eye_in_hand\n");
  const Dataset with_settings = loadDataset(dir.path());
  EXPECT_EQ(with_settings.settings_file, (dir / "dataset.yaml").string());
  EXPECT_EQ(solverFailureHint(with_settings, Status::kDegenerateMotion),
            "the flange poses are those of " + (dir / "poses.csv").string() +
                ", read as pose_format xyz_mm_rpy_deg (see " + (dir / "dataset.yaml").string() +
                "); if the robot did turn between the images, check that file's rotation "
                "columns and the pose_format");
  EXPECT_EQ(solverFailureHint(with_settings, Status::kNoConvergence),
            "check dataset.yaml's mount (eye_to_hand / eye_in_hand), the usual cause: the "
            "dataset was solved as eye_in_hand (see " +
                (dir / "dataset.yaml").string() + ")");
  EXPECT_EQ(solverFailureHint(with_settings, Status::kTooFewSamples), "");
  EXPECT_EQ(solverFailureHint(with_settings, Status::kSuccess), "");

  TempDir bare;
  writeDataset(bare, "");
  const Dataset defaults = loadDataset(bare.path());
  EXPECT_EQ(defaults.settings_file, "");
  EXPECT_NE(solverFailureHint(defaults, Status::kNoConvergence)
                .find("solved as eye_to_hand (the default: " + bare.path().string() +
                      " has no dataset.yaml)"),
            std::string::npos)
      << solverFailureHint(defaults, Status::kNoConvergence);
}

}  // namespace
}  // namespace pickcell::calibration
