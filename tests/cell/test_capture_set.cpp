// CaptureSet against the real file system: the dataset files it writes (loaded back with
// calibration::loadDataset), appending, reopening, the duplicate-pose tolerance, archiving, and
// failed writes that must leave the set as it was.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <random>
#include <cctype>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibration/dataset.hpp"
#include "cell/capture_set.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::cell {
namespace {

namespace fs = std::filesystem;
using geometry::Transform;
using pickcell::testing::TempDir;

constexpr const char* kHeader = "image,x,y,z,roll,pitch,yaw\n";

vision::TargetSpec board() {
  return pickcell::testing::makeGrid(vision::TargetType::kCirclesAsymmetric, 11, 4, 15.0, 9.0);
}

vision::CameraIntrinsics lens() {
  return pickcell::testing::smallCamera();
}

// A small grey image whose pixels depend on `seed` (CaptureSet does not care about its size).
cv::Mat image(int seed) {
  cv::Mat m(24, 32, CV_8UC1);
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c)
      m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(seed * 37 + r * 5 + c);
  }
  return m;
}

// Flange poses with many significant digits, ~0.5 m from the base, pointing down.
Transform pose(int i) {
  return geometry::fromXyzMmRpyDeg({412.3456789 + 13.7 * i, -20.123456 + 3.3 * i, 301.25 - i / 3.0,
                                    179.3 - 1.7 * i, 2.5 + i / 7.0, 90.0 + 7.1 * i});
}

std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

void expectSamePose(const Transform& a, const Transform& b, double tol) {
  EXPECT_LE(geometry::translationDistance(a, b), tol);
  EXPECT_LE(geometry::rotationAngleDeg(a, b), tol);
}

TEST(CaptureSet, ANewSetWritesTheDatasetFilesAndLoadsAsADataset) {
  TempDir dir;
  const fs::path at = dir / "state/capture";  // the parent does not exist yet
  CaptureSet set(at, board(), lens());
  EXPECT_EQ(set.size(), 0u);
  EXPECT_EQ(set.directory(), at);
  for (const char* name : {"target.yaml", "camera.yaml", "dataset.yaml", "poses.csv"}) {
    EXPECT_TRUE(fs::is_regular_file(at / name)) << name;
  }
  EXPECT_TRUE(fs::is_directory(at / "images"));
  EXPECT_EQ(readFile(at / "poses.csv"), kHeader);

  set.append(image(1), pose(0));
  set.append(image(2), pose(1));
  const calibration::Dataset d = calibration::loadDataset(at);
  EXPECT_EQ(d.mount, geometry::Mount::kEyeToHand);
  EXPECT_EQ(d.pose_format, geometry::PoseConvention::kXyzMmRpyDeg);
  EXPECT_EQ(d.target.type, vision::TargetType::kCirclesAsymmetric);
  EXPECT_EQ(d.target.rows, 11);
  EXPECT_EQ(d.target.cols, 4);
  EXPECT_DOUBLE_EQ(d.target.spacing_mm, 15.0);
  EXPECT_DOUBLE_EQ(d.target.diameter_mm, 9.0);
  ASSERT_TRUE(d.camera.has_value());
  EXPECT_EQ(d.camera->width, 640);
  EXPECT_EQ(d.camera->height, 480);
  EXPECT_DOUBLE_EQ(d.camera->fx, lens().fx);
  EXPECT_DOUBLE_EQ(d.camera->cy, lens().cy);
  EXPECT_DOUBLE_EQ(d.camera->distortion[0], -0.15);
  EXPECT_EQ(d.camera->calibrated, lens().calibrated);
  ASSERT_EQ(d.entries.size(), 2u);
  EXPECT_EQ(d.entries[0].image_text, "images/0001.png");
  EXPECT_EQ(d.entries[1].image_text, "images/0002.png");
  EXPECT_EQ(d.entries[1].image, at / "images/0002.png");
  EXPECT_TRUE(fs::is_regular_file(d.entries[1].image));
  expectSamePose(d.entries[0].base_T_flange, pose(0), 1e-9);
  expectSamePose(d.entries[1].base_T_flange, pose(1), 1e-9);
}

TEST(CaptureSet, AppendWritesTheImageAndThenItsRow) {
  TempDir dir;
  CaptureSet set(dir / "capture", board(), lens());
  set.append(image(7), pose(0));
  ASSERT_EQ(set.size(), 1u);
  const cv::Mat back = cv::imread((dir / "capture/images/0001.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(back.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(back, image(7), cv::NORM_INF), 0.0);
  const auto rows = lines(readFile(dir / "capture/poses.csv"));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0] + "\n", kHeader);
  EXPECT_EQ(rows[1].rfind("images/0001.png,", 0), 0u) << rows[1];
  EXPECT_TRUE(set.poses()[0].isApprox(pose(0), 1e-15));
  // No temporary file is left behind.
  for (const auto& entry : fs::directory_iterator(dir / "capture")) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos) << entry.path();
  }
  // An image that cannot be encoded records nothing.
  EXPECT_THROW(set.append(cv::Mat(), pose(1)), InputError);
  EXPECT_EQ(set.size(), 1u);
  EXPECT_EQ(lines(readFile(dir / "capture/poses.csv")).size(), 2u);
}

TEST(CaptureSet, ReopeningAnExistingSetContinuesItsPosesAndNumbering) {
  TempDir dir;
  {
    CaptureSet set(dir / "capture", board(), lens());
    for (int i = 0; i < 3; ++i) set.append(image(i), pose(i));
  }
  CaptureSet set(dir / "capture", board(), lens());
  ASSERT_EQ(set.size(), 3u);
  for (int i = 0; i < 3; ++i)
    expectSamePose(set.poses()[static_cast<std::size_t>(i)], pose(i), 1e-9);
  EXPECT_TRUE(set.contains(pose(1)));
  set.append(image(3), pose(3));
  EXPECT_TRUE(fs::is_regular_file(dir / "capture/images/0004.png"));
  const auto rows = lines(readFile(dir / "capture/poses.csv"));
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[4].rfind("images/0004.png,", 0), 0u) << rows[4];
  EXPECT_EQ(calibration::loadDataset(dir / "capture").entries.size(), 4u);
}

// A set without samples (just created, or just archived) must open again: the daemon opens the
// capture set at every start.
TEST(CaptureSet, ReopeningAnEmptySetGivesAnEmptySet) {
  TempDir dir;
  { CaptureSet set(dir / "capture", board(), lens()); }
  std::unique_ptr<CaptureSet> set;
  ASSERT_NO_THROW(set = std::make_unique<CaptureSet>(dir / "capture", board(), lens()));
  EXPECT_EQ(set->size(), 0u);
  set->append(image(1), pose(0));
  EXPECT_TRUE(fs::is_regular_file(dir / "capture/images/0001.png"));
  EXPECT_EQ(calibration::loadDataset(dir / "capture").entries.size(), 1u);
}

TEST(CaptureSet, ContainsMatchesWithinAThousandthOfAMillimetreAndDegree) {
  TempDir dir;
  CaptureSet set(dir / "capture", board(), lens());
  EXPECT_FALSE(set.contains(pose(0)));
  set.append(image(1), pose(0));
  set.append(image(2), pose(5));
  const Eigen::Vector3d direction = Eigen::Vector3d(1, -2, 0.5).normalized();
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1, -0.7).normalized();
  const auto moved = [&](double mm, double deg) {
    return pose(5) *
           geometry::makeTransform(geometry::fromRotationVector(geometry::degToRad(deg) * axis),
                                   mm * direction);
  };
  EXPECT_TRUE(set.contains(pose(5)));
  EXPECT_TRUE(set.contains(moved(0.0009, 0)));
  EXPECT_FALSE(set.contains(moved(0.0011, 0)));
  EXPECT_TRUE(set.contains(moved(0, 0.0009)));
  EXPECT_FALSE(set.contains(moved(0, 0.0011)));
  EXPECT_TRUE(set.contains(moved(0.0009, 0.0009)));
  EXPECT_FALSE(set.contains(moved(0.0009, 0.0011)));
  EXPECT_FALSE(set.contains(moved(0.0011, 0.0009)));
  EXPECT_FALSE(set.contains(pose(3)));
}

std::string utcStampAt(std::chrono::system_clock::time_point when) {
  const std::time_t t = std::chrono::system_clock::to_time_t(when);
  std::tm utc{};
  gmtime_r(&t, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%dT%H%M%SZ", &utc);
  return text;
}

TEST(CaptureSet, ArchiveRenamesTheWholeSetWithTheUtcTimeAndStartsAnEmptyOne) {
  TempDir dir;
  const fs::path at = dir / "capture";
  CaptureSet set(at, board(), lens());
  set.append(image(1), pose(0));
  set.append(image(2), pose(1));
  const std::string poses_before = readFile(at / "poses.csv");

  const auto before = std::chrono::system_clock::now();
  const fs::path archived = set.archive();
  const auto after = std::chrono::system_clock::now();
  const std::string name = archived.filename().string();
  // capture-YYYYMMDDTHHMMSSZ (checked by hand: GCC 12 warns inside <regex> under ASan).
  ASSERT_EQ(name.size(), std::string("capture-").size() + 16) << name;
  const std::string stamp = name.substr(8);
  EXPECT_EQ(name.substr(0, 8), "capture-") << name;
  for (std::size_t i = 0; i < stamp.size(); ++i) {
    const bool digit = std::isdigit(static_cast<unsigned char>(stamp[i])) != 0;
    EXPECT_TRUE(i == 8 ? stamp[i] == 'T' : i == 15 ? stamp[i] == 'Z' : digit) << name;
  }
  EXPECT_GE(stamp, utcStampAt(before));
  EXPECT_LE(stamp, utcStampAt(after));
  EXPECT_EQ(archived.parent_path(), dir.path());
  // Kept whole and loadable.
  EXPECT_EQ(readFile(archived / "poses.csv"), poses_before);
  const calibration::Dataset old = calibration::loadDataset(archived);
  ASSERT_EQ(old.entries.size(), 2u);
  EXPECT_TRUE(fs::is_regular_file(archived / "images/0002.png"));
  EXPECT_TRUE(fs::is_regular_file(archived / "target.yaml"));
  // The new set is empty, with its description files.
  EXPECT_EQ(set.size(), 0u);
  EXPECT_TRUE(set.poses().empty());
  EXPECT_FALSE(set.contains(pose(0)));
  EXPECT_EQ(readFile(at / "poses.csv"), kHeader);
  EXPECT_TRUE(fs::is_regular_file(at / "camera.yaml"));
  EXPECT_TRUE(fs::is_empty(at / "images"));

  // Empty: nothing happens.
  EXPECT_TRUE(set.archive().empty());
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 2);

  // A second archive within the same second gets its own name.
  set.append(image(3), pose(2));
  const fs::path second = set.archive();
  EXPECT_NE(second, archived);
  EXPECT_EQ(calibration::loadDataset(second).entries.size(), 1u);
  EXPECT_EQ(calibration::loadDataset(archived).entries.size(), 2u);
  set.append(image(4), pose(3));
  EXPECT_TRUE(fs::is_regular_file(at / "images/0001.png"));
}

TEST(CaptureSet, AnImageThatCannotBeWrittenThrowsAndChangesNothing) {
  TempDir dir;
  const fs::path at = dir / "capture";
  CaptureSet set(at, board(), lens());
  set.append(image(1), pose(0));
  set.append(image(2), pose(1));
  const std::string poses_before = readFile(at / "poses.csv");
  // images/ replaced by a regular file: the image cannot be written (tests run as root, so
  // permissions would not stop the write).
  fs::remove_all(at / "images");
  dir.write("capture/images", "not a directory");
  try {
    set.append(image(3), pose(2));
    ADD_FAILURE() << "append did not throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("images/0003.png"), std::string::npos) << e.what();
  }
  EXPECT_EQ(set.size(), 2u);
  EXPECT_FALSE(set.contains(pose(2)));
  EXPECT_EQ(readFile(at / "poses.csv"), poses_before);
  // Repaired, the next capture takes the number the failed one would have had.
  fs::remove(at / "images");
  fs::create_directory(at / "images");
  set.append(image(3), pose(2));
  EXPECT_EQ(set.size(), 3u);
  EXPECT_TRUE(fs::is_regular_file(at / "images/0003.png"));
}

TEST(CaptureSet, APosesFileThatCannotBeReplacedThrowsAndChangesNothing) {
  TempDir dir;
  const fs::path at = dir / "capture";
  CaptureSet set(at, board(), lens());
  set.append(image(1), pose(0));
  const std::string poses_before = readFile(at / "poses.csv");
  fs::remove(at / "poses.csv");
  fs::create_directory(at / "poses.csv");  // the rename over it fails
  EXPECT_THROW(set.append(image(2), pose(1)), InputError);
  EXPECT_EQ(set.size(), 1u);
  EXPECT_FALSE(set.contains(pose(1)));
  fs::remove(at / "poses.csv");
  dir.write("capture/poses.csv", poses_before);
  // The image written before the failure has no row; the next capture overwrites it.
  set.append(image(5), pose(1));
  ASSERT_EQ(set.size(), 2u);
  const cv::Mat back = cv::imread((at / "images/0002.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(back, image(5), cv::NORM_INF), 0.0);
  EXPECT_EQ(calibration::loadDataset(at).entries.size(), 2u);
}

TEST(CaptureSet, ADirectoryThatCannotBeCreatedOrReadThrowsInputError) {
  TempDir dir;
  dir.write("file", "x");
  EXPECT_THROW(CaptureSet(dir / "file/capture", board(), lens()), InputError);
  dir.write("broken/poses.csv", "image,x,y,z,roll,pitch,yaw\nimages/0001.png,1,2\n");
  try {
    CaptureSet set(dir / "broken", board(), lens());
    ADD_FAILURE() << "a broken poses.csv was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("poses.csv"), std::string::npos) << e.what();
  }
}

// An archive that cannot be renamed (the new name is longer than a file name may be) throws
// InputError and keeps the set as it was.
TEST(CaptureSet, AnArchiveThatCannotBeRenamedThrowsAndKeepsTheSet) {
  TempDir dir;
  const fs::path at = dir / std::string(245, 'c');
  CaptureSet set(at, board(), lens());
  set.append(image(1), pose(0));
  const std::string poses_before = readFile(at / "poses.csv");
  EXPECT_THROW(set.archive(), InputError);
  EXPECT_EQ(set.size(), 1u);
  EXPECT_EQ(readFile(at / "poses.csv"), poses_before);
  set.append(image(2), pose(1));
  EXPECT_EQ(calibration::loadDataset(at).entries.size(), 2u);
}

TEST(CaptureSet, PosesRoundTripThroughPosesCsvToANanometre) {
  TempDir dir;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<Transform> poses;
  {
    CaptureSet set(dir / "capture", board(), lens());
    for (int i = 0; i < 12; ++i) {
      const Eigen::Vector3d w = geometry::degToRad(179.9) * unit(rng) *
                                Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
      const Eigen::Vector3d t(300 + 400 * unit(rng), 500 * unit(rng), 250 + 200 * unit(rng));
      poses.push_back(geometry::makeTransform(geometry::fromRotationVector(w), t));
      set.append(image(i), poses.back());
    }
  }
  CaptureSet reopened(dir / "capture", board(), lens());
  const auto loaded = calibration::loadDataset(dir / "capture").entries;
  ASSERT_EQ(reopened.size(), poses.size());
  ASSERT_EQ(loaded.size(), poses.size());
  double worst_mm = 0;
  double worst_deg = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    for (const Transform& back : {reopened.poses()[i], loaded[i].base_T_flange}) {
      worst_mm = std::max(worst_mm, geometry::translationDistance(back, poses[i]));
      worst_deg = std::max(worst_deg, geometry::rotationAngleDeg(back, poses[i]));
    }
  }
  std::printf("[ measured ] poses.csv round trip: worst %.3g mm %.3g deg\n", worst_mm, worst_deg);
  EXPECT_LE(worst_mm, 1e-9);
  EXPECT_LE(worst_deg, 1e-9);
}

vision::TargetSpec parsed(const vision::TargetSpec& target) {
  return vision::parseTarget(YAML::Load(vision::targetYaml(target)), "target.yaml");
}

void expectSameGrid(const vision::TargetSpec& a, const vision::TargetSpec& b) {
  EXPECT_EQ(a.type, b.type);
  EXPECT_EQ(a.rows, b.rows);
  EXPECT_EQ(a.cols, b.cols);
  EXPECT_DOUBLE_EQ(a.spacing_mm, b.spacing_mm);
  EXPECT_DOUBLE_EQ(a.diameter_mm, b.diameter_mm);
  const auto pa = vision::objectPoints(a);
  const auto pb = vision::objectPoints(b);
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_LT((pa[i] - pb[i]).norm(), 1e-12);
}

TEST(CaptureSet, TargetYamlRoundTripsThroughParseTarget) {
  using pickcell::testing::makeGrid;
  expectSameGrid(parsed(board()), board());
  const auto symmetric = makeGrid(vision::TargetType::kCirclesSymmetric, 6, 8, 12.5, 6.25);
  expectSameGrid(parsed(symmetric), symmetric);
  const auto chess = makeGrid(vision::TargetType::kChessboard, 7, 10, 24.75);
  expectSameGrid(parsed(chess), chess);
  EXPECT_EQ(vision::targetYaml(chess).find("diameter_mm"), std::string::npos) << vision::targetYaml(chess);

  vision::TargetSpec tags;
  tags.type = vision::TargetType::kAprilTag;
  tags.family = "25h9";
  tags.tags.push_back({3, 40.0, geometry::fromXyzMmRpyDeg({-30.5, 20.25, 0, 0, 0, 0})});
  tags.tags.push_back({17, 35.5, geometry::fromXyzMmRpyDeg({60, -10.125, 1.5, 0.5, -1, 33.3})});
  const vision::TargetSpec back = parsed(tags);
  EXPECT_EQ(back.type, vision::TargetType::kAprilTag);
  EXPECT_EQ(back.family, "25h9");
  ASSERT_EQ(back.tags.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.tags[i].id, tags.tags[i].id);
    EXPECT_DOUBLE_EQ(back.tags[i].size_mm, tags.tags[i].size_mm);
    expectSamePose(back.tags[i].board_T_tag, tags.tags[i].board_T_tag, 1e-9);
  }
  const auto pa = vision::objectPoints(back);
  const auto pb = vision::objectPoints(tags);
  ASSERT_EQ(pa.size(), 8u);
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_LT((pa[i] - pb[i]).norm(), 1e-9);
}

}  // namespace
}  // namespace pickcell::cell
