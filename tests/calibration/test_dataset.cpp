// Dataset reading: target.yaml, camera.yaml, dataset.yaml and poses.csv, good and bad.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "calibration/dataset.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"
#include "vision/target.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using geometry::PoseConvention;

using pickcell::testing::TempDir;

// Expects `fn` to throw InputError whose file ends with `file`, with the given line (-1: any),
// key and a message containing `fragment`.
template <typename Fn>
void expectInputError(Fn fn, const std::string& file, int line, const std::string& key,
                      const std::string& fragment) {
  try {
    fn();
    ADD_FAILURE() << "no InputError thrown (expected " << fragment << ")";
  } catch (const InputError& e) {
    EXPECT_TRUE(e.file().size() >= file.size() &&
                e.file().compare(e.file().size() - file.size(), file.size(), file) == 0)
        << "file " << e.file() << " in: " << e.what();
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << e.what();
    }
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

vision::TargetSpec parseTargetText(const std::string& text) {
  return vision::parseTarget(YAML::Load(text), "target.yaml");
}

void expectTargetError(const std::string& text, int line, const std::string& key,
                       const std::string& fragment) {
  expectInputError([&] { parseTargetText(text); }, "target.yaml", line, key, fragment);
}

TEST(TargetYaml, ParsesEachType) {
  auto t = parseTargetText(
      "type: circles_asymmetric\nrows: 4\ncols: 11\nspacing_mm: 20\n"
      "diameter_mm: 12\n");
  EXPECT_EQ(t.type, vision::TargetType::kCirclesAsymmetric);
  EXPECT_EQ(t.rows, 4);
  EXPECT_EQ(t.cols, 11);
  EXPECT_DOUBLE_EQ(t.spacing_mm, 20);
  EXPECT_DOUBLE_EQ(t.diameter_mm, 12);
  EXPECT_EQ(t.pointCount(), 44);

  t = parseTargetText("type: chessboard\nrows: 6\ncols: 9\nspacing_mm: 23.6\n");
  EXPECT_EQ(t.type, vision::TargetType::kChessboard);
  EXPECT_EQ(t.pointCount(), 54);

  t = parseTargetText("type: apriltag\nfamily: 36h11\nsize_mm: 48\nid: 3\n");
  ASSERT_EQ(t.tags.size(), 1u);
  EXPECT_EQ(t.tags[0].id, 3);
  EXPECT_DOUBLE_EQ(t.tags[0].size_mm, 48);
  EXPECT_TRUE(t.tags[0].board_T_tag.isApprox(geometry::Transform::Identity()));
}

TEST(TargetYaml, ParsesTagListWithPoseAndMatrix) {
  const auto t = parseTargetText(
      "type: apriltag\nsize_mm: 30\ntags:\n"
      "  - {id: 1, pose: {x: 100, y: 0, z: 0, roll: 0, pitch: 0, yaw: 90}}\n"
      "  - {id: 2, size_mm: 40, matrix: [1,0,0,0, 0,1,0,50, 0,0,1,0, 0,0,0,1]}\n");
  ASSERT_EQ(t.tags.size(), 2u);
  EXPECT_DOUBLE_EQ(t.tags[0].size_mm, 30);
  EXPECT_DOUBLE_EQ(t.tags[1].size_mm, 40);
  EXPECT_NEAR(t.tags[0].board_T_tag.translation().x(), 100, 1e-12);
  // yaw 90: the tag's x axis is the board's y axis.
  EXPECT_NEAR(t.tags[0].board_T_tag.linear()(1, 0), 1.0, 1e-12);
  EXPECT_NEAR(t.tags[1].board_T_tag.translation().y(), 50, 1e-12);
  EXPECT_EQ(t.pointCount(), 8);
}

TEST(TargetYaml, RejectsBadInputNamingKeyAndLine) {
  expectTargetError("type: circles\nrows: 4\n", 1, "type", "expected one of circles_asymmetric");
  expectTargetError("rows: 4\n", 1, "type", "is missing");
  expectTargetError("type: chessboard\nrows: 1\ncols: 9\nspacing_mm: 20\n", 2, "rows",
                    "expected at least 2");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9.5\nspacing_mm: 20\n", 3, "cols",
                    "expected an integer");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9\nspacing_mm: -2\n", 4, "spacing_mm",
                    "expected a length > 0");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9\nspacing_mm: abc\n", 4, "spacing_mm",
                    "expected a number");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9\nspacing_mm: .inf\n", 4, "spacing_mm",
                    "not finite");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9\nspacing_mm: 20\ndiameter_mm: 5\n", 5,
                    "diameter_mm", "not a known key");
  expectTargetError("type: chessboard\nrows: 6\ncols: 9\nspacing: 20\n", 4, "spacing",
                    "allowed: type, rows, cols, spacing_mm");
  expectTargetError("type: circles_symmetric\nrows: 4\ncols: 5\nspacing_mm: 20\ndiameter_mm: 20\n",
                    5, "diameter_mm", "expected less than spacing_mm");
  expectTargetError("type: circles_symmetric\nrows: 4\ncols: 5\nspacing_mm: 20\n", 1, "diameter_mm",
                    "is missing");
  expectTargetError("type: chessboard\nrows: [6]\ncols: 9\nspacing_mm: 20\n", 2, "rows",
                    "is a list, expected an integer");
  expectTargetError("type: chessboard\nrows:\ncols: 9\nspacing_mm: 20\n", -1, "rows",
                    "has no value");
  expectTargetError("type: apriltag\nfamily: 36h12\nsize_mm: 48\nid: 0\n", 2, "family",
                    "expected one of 36h11");
  expectTargetError("type: apriltag\nsize_mm: 48\nid: 600\n", 3, "id", "0..586");
  expectTargetError("type: apriltag\nsize_mm: 48\n", 1, "id", "give either 'id'");
  expectTargetError("type: apriltag\nid: 1\n", 1, "size_mm", "is missing");
  expectTargetError(
      "type: apriltag\nsize_mm: 30\ntags:\n  - {id: 1, pose: {x: 0, y: 0, z: 0, roll: 0, "
      "pitch: 0, yaw: 0}}\n  - {id: 1, pose: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}}\n",
      5, "tags[1].id", "an earlier tag");
  // Angles may be left out (they are 0), positions may not: every transform in the project's
  // files is read the same way.
  expectTargetError(
      "type: apriltag\nsize_mm: 30\ntags:\n  - {id: 1, pose: {x: 0, y: 0, roll: 5}}\n", 4,
      "tags[0].pose.z", "is missing");
  expectTargetError("type: apriltag\nsize_mm: 30\ntags:\n  - {id: 1}\n", 4, "tags[0].pose",
                    "exactly one of");
  expectTargetError(
      "type: apriltag\nsize_mm: 30\ntags:\n  - {id: 1, matrix: [2,0,0,0, 0,1,0,0, 0,0,1,0, "
      "0,0,0,1]}\n",
      4, "tags[0].matrix", "not a rigid transform");
  expectTargetError("- 1\n- 2\n", 1, "", "expected a mapping");
}

TEST(TargetYaml, LoadFileReportsMissingFileAndSyntaxErrors) {
  TempDir dir;
  const std::string missing = (dir.path() / "target.yaml").string();
  expectInputError([&] { vision::loadTargetFile(missing); }, "target.yaml", 0, "", "not found");
  dir.write("target.yaml", "type: chessboard\nrows: [6\ncols: 9\n");
  expectInputError([&] { vision::loadTargetFile(missing); }, "target.yaml", -1, "",
                   "not valid YAML");
  dir.write("target.yaml", "");
  expectInputError([&] { vision::loadTargetFile(missing); }, "target.yaml", 0, "", "is empty");
}

const std::string kHeader = "image,x,y,z,roll,pitch,yaw\n";

TEST(PosesCsv, ParsesRowsCommentsBlankLinesAndQuotes) {
  const std::string text = "\xEF\xBB\xBF# recorded 2024-05-01\n" +
                           std::string("image, x ,y,z,roll,pitch,yaw\r\n") +
                           "\n"
                           "a.png,100,200,300,180,0,90\r\n"
                           "   # a comment line\n"
                           "\"b, with comma.png\",+1e2,-200.5,300,0,45,-90\n"
                           "/abs/c.png,0,0,500,10,20,30";  // no final newline
  const auto entries = parsePosesCsv(text, "poses.csv", PoseConvention::kXyzMmRpyDeg, "/data/set");
  ASSERT_EQ(entries.size(), 3u);
  EXPECT_EQ(entries[0].line, 4);
  EXPECT_EQ(entries[0].image, fs::path("/data/set/a.png"));
  EXPECT_EQ(entries[0].image_text, "a.png");
  EXPECT_NEAR(entries[0].base_T_flange.translation().y(), 200, 1e-12);
  const auto rpy = geometry::toXyzMmRpyDeg(entries[0].base_T_flange);
  EXPECT_NEAR(std::abs(rpy.roll_deg), 180, 1e-9);
  EXPECT_NEAR(rpy.yaw_deg, 90, 1e-9);
  EXPECT_EQ(entries[1].line, 6);
  EXPECT_EQ(entries[1].image_text, "b, with comma.png");
  EXPECT_NEAR(entries[1].base_T_flange.translation().x(), 100, 1e-12);
  EXPECT_EQ(entries[2].image, fs::path("/abs/c.png"));
  EXPECT_EQ(entries[2].line, 7);
}

TEST(PosesCsv, ColumnsMayComeInAnyOrder) {
  const auto entries = parsePosesCsv("yaw,pitch,roll,z,y,x,image\n90,0,0,300,200,100,i.png\n",
                                     "poses.csv", PoseConvention::kXyzMmRpyDeg, "d");
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_NEAR(entries[0].base_T_flange.translation().x(), 100, 1e-12);
  EXPECT_NEAR(entries[0].base_T_flange.translation().z(), 300, 1e-12);
  EXPECT_NEAR(geometry::toXyzMmRpyDeg(entries[0].base_T_flange).yaw_deg, 90, 1e-9);
}

TEST(PosesCsv, OtherConventionsUseTheirColumns) {
  const auto entries = parsePosesCsv(
      "image,tx,ty,tz,tux,tuy,tuz\nf.png,0.719437,-0.0332613,0.412152,3.05894,0.00390122,0."
      "105226\n",
      "poses.csv", PoseConvention::kXyzMThetau, "d");
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_NEAR(entries[0].base_T_flange.translation().x(), 719.437, 1e-9);
  const Eigen::AngleAxisd aa(entries[0].base_T_flange.linear());
  EXPECT_NEAR(aa.angle(),
              std::sqrt(3.05894 * 3.05894 + 0.00390122 * 0.00390122 + 0.105226 * 0.105226), 1e-9);
}

void expectCsvError(const std::string& text, PoseConvention format, int line,
                    const std::string& key, const std::string& fragment) {
  expectInputError([&] { parsePosesCsv(text, "poses.csv", format, "d"); }, "poses.csv", line, key,
                   fragment);
}

TEST(PosesCsv, RejectsBadInputNamingLineAndColumn) {
  const auto mm = PoseConvention::kXyzMmRpyDeg;
  expectCsvError("", mm, 0, "", "is empty");
  expectCsvError("# only a comment\n\n", mm, 0, "", "is empty");
  expectCsvError(kHeader, mm, 0, "", "no samples");
  expectCsvError("a.png,1,2,3,4,5,6\n", mm, 1, "", "the first line must be the header");
  expectCsvError("image,x,y,z,roll,pitch\n", mm, 1, "", "expected 'image,x,y,z,roll,pitch,yaw'");
  expectCsvError("image,x,y,z,roll,pitch,yaw,extra\n", mm, 1, "", "expected 'image,x,y,z");
  expectCsvError("image,x,x,z,roll,pitch,yaw\n", mm, 1, "x", "appears twice");
  expectCsvError("image,tx,ty,tz,tux,tuy,tuz\na,1,2,3,0,0,0\n", mm, 1, "",
                 "set 'pose_format: xyz_m_thetau' in dataset.yaml");
  expectCsvError(kHeader + "a.png,100,200,300,0,0,0\nb.png,100,200,300,0,0\n", mm, 3, "",
                 "has 6 fields, expected 7");
  expectCsvError(kHeader + "a.png,100,200,300,0,0,0\n\n# c\nb.png,100,2x0,300,0,0,0\n", mm, 5, "y",
                 "is '2x0', expected a number");
  expectCsvError(kHeader + "a.png,100,200,,0,0,0\n", mm, 2, "z", "is '', expected a number");
  expectCsvError(kHeader + "a.png,100,200,300,0,nan,0\n", mm, 2, "pitch", "");
  expectCsvError(kHeader + ",100,200,300,0,0,0\n", mm, 2, "image", "is empty");
  expectCsvError(kHeader + "\"a.png,100,200,300,0,0,0\n", mm, 2, "", "no closing quote");
  expectCsvError("image,x,y,z,qw,qx,qy,qz\na,100,200,300,0.5,0.5,0.5,0.2\n",
                 PoseConvention::kXyzMmQuatWxyz, 2, "", "quaternion norm");
  // Trailing comma = an extra, empty field.
  expectCsvError(kHeader + "a.png,100,200,300,0,0,0,\n", mm, 2, "", "has 8 fields");
}

// A repeated row is a mistake in the file, whether it repeats the pose too or not.
TEST(PosesCsv, RepeatedImagesAreAnError) {
  const auto mm = PoseConvention::kXyzMmRpyDeg;
  const std::string a = "a.png,500,0,300,180,0,0\n";
  const std::string b = "b.png,520,10,300,175,2,10\n";
  expectCsvError(kHeader + a + b + a, mm, 4, "image",
                 "repeats line 2 (image 'a.png', same pose), expected each image once");
  expectCsvError(kHeader + a + b + "a.png,500,0,301,180,0,0\n", mm, 4, "image",
                 "is 'a.png' again (line 2 has it with another pose), expected one pose per image");
  // The same file however it is written.
  expectCsvError(kHeader + a + "# c\n./x/../a.png,501,0,300,180,0,0\n", mm, 4, "image",
                 "line 2 has it with another pose");
  expectCsvError(kHeader + a + "/abs/a.png,500,0,300,180,0,0\n/abs/./a.png,500,0,300,180,0,0\n", mm,
                 4, "image", "repeats line 3");
  // The message names the file.
  try {
    parsePosesCsv(kHeader + a + a, "/data/set/poses.csv", mm, "/data/set");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "/data/set/poses.csv:3: key 'image': repeats line 2 (image 'a.png', same pose), "
              "expected each image once");
  }
  // Different images at the same pose are fine (several shots at one stop).
  EXPECT_EQ(parsePosesCsv(kHeader + a + "a2.png,500,0,300,180,0,0\n", "poses.csv", mm, "d").size(),
            2u);
}

// Values no robot reports are refused where they are written, not left to fail the solver.
TEST(PosesCsv, NonFiniteAndAbsurdValuesAreRefusedAtTheirColumn) {
  const auto mm = PoseConvention::kXyzMmRpyDeg;
  expectCsvError(kHeader + "a.png,1e300,0,300,180,0,0\n", mm, 2, "x",
                 "is '1e300', expected |x| <= 1000000 mm (1 km)");
  expectCsvError(kHeader + "a.png,500,0,-2e6,180,0,0\n", mm, 2, "z", "is '-2e6', expected |z|");
  expectCsvError(kHeader + "a.png,500,0,300,180,0,1e5\n", mm, 2, "yaw",
                 "is '1e5', expected |yaw| <= 720 deg (two turns)");
  expectCsvError(kHeader + "a.png,500,0,300,inf,0,0\n", mm, 2, "roll",
                 "is not finite, expected a finite number");
  expectCsvError(kHeader + "a.png,500,-infinity,300,0,0,0\n", mm, 2, "y", "is not finite");
  expectCsvError(kHeader + "a.png,500,0,300,0,NaN,0\n", mm, 2, "pitch", "is not finite");
  // Beyond the range of a double.
  expectCsvError(kHeader + "a.png,1e400,0,300,0,0,0\n", mm, 2, "x",
                 "is '1e400' (beyond a double's range), expected |x| <= 1000000 mm");
  expectCsvError(kHeader + "a.png,500,1e-400,300,0,0,0\n", mm, 2, "y", "is '1e-400' (beyond");
  expectCsvError("image,x,y,z,rx,ry,rz\na.png,0.5,0,0.3,0,100,0\n", PoseConvention::kXyzMRotvecRad,
                 2, "ry", "is '100', expected |ry| <= 12.566 rad");
  expectCsvError("image,x,y,z,rx,ry,rz\na.png,0.5,0,3000,0,0,0\n", PoseConvention::kXyzMRotvecRad,
                 2, "z", "expected |z| <= 1000 m (1 km; for values in mm, divide them by 1000");
  expectCsvError("image,tx,ty,tz,tux,tuy,tuz\na,0.5,0,0.3,0,0,-1e10\n", PoseConvention::kXyzMThetau,
                 2, "tuz", "expected |tuz| <= 12.566 rad");
  expectCsvError("image,x,y,z,qw,qx,qy,qz\na,500,0,300,1,5,0,0\n", PoseConvention::kXyzMmQuatWxyz,
                 2, "qx", "is '5', expected |qx| <= 1 (a unit quaternion)");
  std::string matrix_header = "image";
  for (const auto& name : geometry::columnNames(PoseConvention::kMatrix))
    matrix_header += "," + name;
  expectCsvError(matrix_header + "\na,1,0,0,1e300,0,1,0,0,0,0,1,0,0,0,0,1\n",
                 PoseConvention::kMatrix, 2, "m03", "expected |m03| <= 1000000 mm");
  expectCsvError(matrix_header + "\na,1,0,0,500,0,1e9,0,0,0,0,1,0,0,0,0,1\n",
                 PoseConvention::kMatrix, 2, "m11", "expected |m11| <= 1 (a rotation matrix)");
  // Large but possible values pass: 50 m along a track, an angle written as 359.5 or -540.
  EXPECT_NO_THROW(
      parsePosesCsv(kHeader + "a.png,50000,0,300,359.5,0,-540\n", "poses.csv", mm, "d"));
}

TEST(PosesCsv, MetresWhereMillimetresAreExpectedIsAnError) {
  const auto mm = PoseConvention::kXyzMmRpyDeg;
  expectCsvError(kHeader + "a.png,0.7,-0.03,0.41,180,0,0\nb.png,0.5,0.1,0.4,170,5,0\n", mm, 0, "",
                 "look like metres");
  // One plausible mm sample is enough to accept the file.
  EXPECT_NO_THROW(parsePosesCsv(kHeader + "a.png,0.7,-0.03,0.41,180,0,0\nb.png,500,1,400,1,5,0\n",
                                "poses.csv", mm, "d"));
  // And the reverse slip in a metre convention.
  expectCsvError("image,x,y,z,rx,ry,rz\na.png,700,-30,410,3,0,0\n", PoseConvention::kXyzMRotvecRad,
                 0, "", "look like millimetres given as metres");
}

std::string matrixHeader() {
  std::string header = "image";
  for (const auto& name : geometry::columnNames(PoseConvention::kMatrix)) header += "," + name;
  return header + "\n";
}

TEST(PosesCsv, MetreMatrixAndRosQuaternionAreRead) {
  const auto m = parsePosesCsv(matrixHeader() + "a,0,-1,0,0.1,1,0,0,0,0,0,1,0.25,0,0,0,1\n",
                               "poses.csv", PoseConvention::kMatrixM, "d");
  ASSERT_EQ(m.size(), 1u);
  EXPECT_NEAR((m[0].base_T_flange.translation() - geometry::Vector3(100, 0, 250)).norm(), 0, 1e-9);
  // ROS order, columns in any order (they are found by name).
  const auto q = parsePosesCsv("image,qw,x,y,z,qx,qy,qz\na,0.7071068,0.5,0,0.3,0,0,0.7071068\n",
                               "poses.csv", PoseConvention::kXyzMQuatXyzw, "d");
  ASSERT_EQ(q.size(), 1u);
  EXPECT_NEAR((q[0].base_T_flange.translation() - geometry::Vector3(500, 0, 300)).norm(), 0, 1e-9);
  const geometry::Vector3 x = q[0].base_T_flange.linear() * geometry::Vector3::UnitX();
  EXPECT_NEAR((x - geometry::Vector3::UnitY()).norm(), 0, 1e-6);
  expectCsvError("image,x,y,z,qx,qy,qz,qw\na,0.5,0,0.3,0,0,0.5,0.5\n",
                 PoseConvention::kXyzMQuatXyzw, 2, "", "xyz_m_quat_xyzw: quaternion norm");
}

// A header cannot tell a metre convention from its mm twin with the same column names: the hint
// names the mm one and its metre twin, and pose_format chooses.
TEST(PosesCsv, SharedHeadersNameBothTwins) {
  const auto rpy = PoseConvention::kXyzMmRpyDeg;
  expectCsvError("image,x,y,z,qx,qy,qz,qw\na,0.5,0,0.3,0,0,0,1\n", rpy, 1, "",
                 "set 'pose_format: xyz_mm_quat_wxyz' in dataset.yaml (or 'pose_format: "
                 "xyz_m_quat_xyzw' if the translations are in metres)");
  expectCsvError(matrixHeader() + "a,1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1\n", rpy, 1, "",
                 "set 'pose_format: matrix' in dataset.yaml (or 'pose_format: matrix_m' if");
  expectCsvError("image,x,y,z,rx,ry,rz\na,0.5,0,0.3,0,0,0\n", rpy, 1, "",
                 "set 'pose_format: xyz_m_rotvec_rad' in dataset.yaml");
}

TEST(PosesCsv, LengthUnitSlipNamesTheLikelyPoseFormat) {
  const std::string quat = "image,x,y,z,qw,qx,qy,qz\n";
  expectCsvError(quat + "a,0.5,0,0.3,1,0,0,0\nb,0.6,0,0.3,1,0,0,0\n",
                 PoseConvention::kXyzMmQuatWxyz, 0, "",
                 "look like metres given as millimetres, but pose_format xyz_mm_quat_wxyz expects "
                 "mm; convert them to mm or set 'pose_format: xyz_m_quat_xyzw'");
  expectCsvError(quat + "a,500,0,300,1,0,0,0\nb,600,0,300,1,0,0,0\n", PoseConvention::kXyzMQuatXyzw,
                 0, "",
                 "look like millimetres given as metres, but pose_format xyz_m_quat_xyzw expects "
                 "metres; convert them to metres or set 'pose_format: xyz_mm_quat_wxyz'");
  expectCsvError(matrixHeader() + "a,1,0,0,0.5,0,1,0,0,0,0,1,0.3,0,0,0,1\n",
                 PoseConvention::kMatrix, 0, "", "set 'pose_format: matrix_m'");
  expectCsvError(matrixHeader() + "a,1,0,0,500,0,1,0,0,0,0,1,300,0,0,0,1\n",
                 PoseConvention::kMatrixM, 0, "", "set 'pose_format: matrix' in dataset.yaml");
  EXPECT_NO_THROW(parsePosesCsv(matrixHeader() + "a,1,0,0,0.5,0,1,0,0,0,0,1,0.3,0,0,0,1\n",
                                "poses.csv", PoseConvention::kMatrixM, "d"));
}

// Radians in xyz_mm_rpy_deg: refused only when every angle is within +-pi, one is beyond 2.5 and,
// read as radians, the orientations span more than 1 rad (see checkAngleUnits).
TEST(PosesCsv, RadiansGivenAsDegreesIsAnErrorAtTheLargestAngle) {
  const auto deg = PoseConvention::kXyzMmRpyDeg;
  const std::string radians = kHeader +
                              "a.png,500,0,300,3.14159,0,0\n"
                              "b.png,520,10,300,2.8,0.3,0.5\n"
                              "c.png,480,-20,310,-2.9,-0.2,1.2\n";
  expectCsvError(radians, deg, 2, "roll",
                 "is 3.14159: every roll, pitch and yaw in the file is within +-pi and, read as "
                 "radians, the orientations span");
  expectCsvError(radians, deg, 2, "roll", "look like radians given as degrees");
  // Two samples are not enough to judge.
  EXPECT_NO_THROW(parsePosesCsv(kHeader + "a.png,500,0,300,3.14159,0,0\nb.png,520,10,300,2.8,0.3,"
                                          "0.5\n",
                                "poses.csv", deg, "d"));
  // Real degrees with small angles: a set holding one orientation with jitter.
  EXPECT_NO_THROW(parsePosesCsv(kHeader + "a.png,500,0,300,0.5,-1.2,2.0\n"
                                          "b.png,520,10,300,-0.8,0.3,-1.5\n"
                                          "c.png,480,-20,310,1.1,0.9,0.2\n"
                                          "d.png,470,-25,320,0,-0.4,1.9\n",
                                "poses.csv", deg, "d"));
  // Near +-3 deg about one orientation: as radians these all point the flange down, within
  // 1 rad of each other, so nothing says radians.
  EXPECT_NO_THROW(parsePosesCsv(kHeader + "a.png,500,0,300,3.0,0,0\n"
                                          "b.png,520,10,300,3.1,0.1,0\n"
                                          "c.png,480,-20,310,-3.1,0,0.2\n",
                                "poses.csv", deg, "d"));
  // One angle beyond pi (real degrees) clears the file.
  EXPECT_NO_THROW(parsePosesCsv(radians + "d.png,500,0,300,179.5,0,0\n", "poses.csv", deg, "d"));
}

const std::string kTarget =
    "type: circles_asymmetric\nrows: 4\ncols: 11\nspacing_mm: 20\n"
    "diameter_mm: 12\n";
const std::string kCamera =
    "width: 640\nheight: 480\nfx: 600\nfy: 601\ncx: 320\ncy: 240\n"
    "distortion: [-0.1, 0.01, 0.001, -0.002, 0]\ncalibrated: false\n";

TEST(Dataset, LoadsADirectory) {
  TempDir dir;
  dir.write("target.yaml", kTarget);
  dir.write("camera.yaml", kCamera);
  dir.write("dataset.yaml",
            "mount: eye_in_hand\npose_format: xyz_m_rotvec_rad\n"
            "robot_sigma_mm: 0.05\nrobot_sigma_deg: 0.01\n");
  dir.write("poses.csv", "image,x,y,z,rx,ry,rz\nimg/1.png,0.5,0.1,0.3,0,0,1.5\n");
  const Dataset d = loadDataset(dir.path());
  EXPECT_EQ(d.mount, Mount::kEyeInHand);
  EXPECT_EQ(d.pose_format, PoseConvention::kXyzMRotvecRad);
  ASSERT_TRUE(d.camera.has_value());
  EXPECT_DOUBLE_EQ(d.camera->fy, 601);
  EXPECT_DOUBLE_EQ(d.camera->distortion[3], -0.002);
  EXPECT_FALSE(d.camera->calibrated);
  ASSERT_TRUE(d.robot_sigma_mm.has_value());
  EXPECT_DOUBLE_EQ(*d.robot_sigma_mm, 0.05);
  EXPECT_DOUBLE_EQ(*d.robot_sigma_deg, 0.01);
  ASSERT_EQ(d.entries.size(), 1u);
  EXPECT_EQ(d.entries[0].image, dir.path() / "img/1.png");
  EXPECT_NEAR(d.entries[0].base_T_flange.translation().x(), 500, 1e-9);
  EXPECT_EQ(d.target.cols, 11);
}

TEST(Dataset, DefaultsWithoutOptionalFiles) {
  TempDir dir;
  dir.write("target.yaml", kTarget);
  dir.write("poses.csv", kHeader + "a.png,500,0,300,180,0,0\n");
  const Dataset d = loadDataset(dir.path());
  EXPECT_EQ(d.mount, Mount::kEyeToHand);
  EXPECT_EQ(d.pose_format, PoseConvention::kXyzMmRpyDeg);
  EXPECT_FALSE(d.camera.has_value());
  EXPECT_FALSE(d.robot_sigma_mm.has_value());
}

TEST(Dataset, RejectsBadFiles) {
  TempDir dir;
  expectInputError([&] { loadDataset(dir.path() / "nope"); }, "nope", 0, "", "does not exist, expected a dataset directory");
  expectInputError([&] { loadDataset(dir.path()); }, "target.yaml", 0, "", "not found");
  dir.write("target.yaml", kTarget);
  expectInputError([&] { loadDataset(dir.path()); }, "poses.csv", 0, "", "not found");
  dir.write("poses.csv", kHeader + "a.png,500,0,300,180,0,0\n");

  dir.write("dataset.yaml", "mount: eye-to-hand\n");
  expectInputError([&] { loadDataset(dir.path()); }, "dataset.yaml", 1, "mount",
                   "expected eye_to_hand or eye_in_hand");
  dir.write("dataset.yaml", "pose_format: xyz_mm_rpy\n");
  expectInputError([&] { loadDataset(dir.path()); }, "dataset.yaml", 1, "pose_format",
                   "expected one of xyz_mm_rpy_deg, xyz_m_rotvec_rad");
  dir.write("dataset.yaml", "mount: eye_to_hand\nrobot_sigma_mm: -1\n");
  expectInputError([&] { loadDataset(dir.path()); }, "dataset.yaml", 2, "robot_sigma_mm",
                   "expected a noise level 0..100 (mm)");
  dir.write("dataset.yaml", "mount: eye_to_hand\nmoutn: x\n");
  expectInputError([&] { loadDataset(dir.path()); }, "dataset.yaml", 2, "moutn", "not a known key");
  dir.write("dataset.yaml", "mount: eye_to_hand\n");

  dir.write("camera.yaml", "width: 640\nheight: 480\nfx: 600\nfy: 600\ncx: 320\ncy: 240\n");
  expectInputError([&] { loadDataset(dir.path()); }, "camera.yaml", 1, "calibrated", "is missing");
  dir.write("camera.yaml",
            "width: 640\nheight: 480\nfx: 0\nfy: 600\ncx: 320\ncy: 240\n"
            "calibrated: true\n");
  expectInputError([&] { loadDataset(dir.path()); }, "camera.yaml", 3, "fx", "focal length > 0");
  dir.write("camera.yaml",
            "width: 640\nheight: 480\nfx: 600\nfy: 600\ncx: 320\ncy: 900\n"
            "calibrated: true\n");
  expectInputError([&] { loadDataset(dir.path()); }, "camera.yaml", 6, "cy", "inside the image");
  dir.write("camera.yaml",
            "width: 640\nheight: 480\nfx: 600\nfy: 600\ncx: 320\ncy: 240\n"
            "distortion: [0, 0, 0, 0]\ncalibrated: true\n");
  expectInputError([&] { loadDataset(dir.path()); }, "camera.yaml", 7, "distortion",
                   "has 4 entries, expected a list of 5 numbers");
  dir.write("camera.yaml",
            "width: 640\nheight: 480\nfx: 600\nfy: 600\ncx: 320\ncy: 240\n"
            "calibrated: maybe\n");
  expectInputError([&] { loadDataset(dir.path()); }, "camera.yaml", 7, "calibrated",
                   "expected true or false");
}

TEST(Dataset, RepeatedAndAbsurdRowsNameThePosesFile) {
  TempDir dir;
  dir.write("target.yaml", kTarget);
  dir.write("poses.csv", kHeader + "a.png,500,0,300,180,0,0\na.png,500,0,300,180,0,0\n");
  expectInputError([&] { loadDataset(dir.path()); }, "poses.csv", 3, "image", "repeats line 2");
  dir.write("poses.csv", kHeader + "a.png,1e300,0,300,180,0,0\n");
  expectInputError([&] { loadDataset(dir.path()); }, "poses.csv", 2, "x", "is '1e300', expected");
}

TEST(Names, RoundTrip) {
  for (auto m : {Mount::kEyeToHand, Mount::kEyeInHand}) EXPECT_EQ(parseMount(mountName(m)), m);
  for (auto m : {IntrinsicsMode::kFixed, IntrinsicsMode::kRefine, IntrinsicsMode::kEstimate}) {
    EXPECT_EQ(parseIntrinsicsMode(intrinsicsModeName(m)), m);
  }
  EXPECT_FALSE(parseMount("eye-to-hand").has_value());
  EXPECT_FALSE(parseIntrinsicsMode("free").has_value());
}

}  // namespace
}  // namespace pickcell::calibration
