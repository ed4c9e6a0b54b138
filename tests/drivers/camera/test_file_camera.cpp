#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "camera/file_camera.hpp"
#include "io/errors.hpp"
#include "support/camera_fixtures.hpp"

namespace pickcell::camera {
namespace {

using std::chrono::milliseconds;

// Each image is filled with a distinct grey level so the test can tell which file came back.
cv::Mat level(int value, int width = 32, int height = 24) {
  return cv::Mat(height, width, CV_8UC1, cv::Scalar(value));
}

TEST(FileCamera, SingleFileGivesTheSameFrameEveryGrab) {
  const auto dir = testing::freshTempDir("single");
  const auto file = dir / "frame.png";
  cv::Mat image = level(0, 40, 30);
  image.at<unsigned char>(3, 7) = 200;  // an asymmetric mark: row/column order must survive
  ASSERT_TRUE(cv::imwrite(file.string(), image));

  FileCamera camera({file, true});
  for (int i = 1; i <= 3; ++i) {
    const GrabResult r = camera.grab(milliseconds(10));
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.image.type(), CV_8UC1);
    EXPECT_EQ(cv::norm(r.image, image, cv::NORM_INF), 0);
    EXPECT_EQ(r.frame_counter, static_cast<std::uint64_t>(i));
  }
  EXPECT_EQ(camera.info().width, 40);
  EXPECT_EQ(camera.info().height, 30);
  // Every grab uses an image up: the daemon must not grab one to test the camera.
  EXPECT_TRUE(camera.info().finite_sequence);
}

TEST(FileCamera, DirectoryInNameOrderWrapsAroundAndConvertsToGrey) {
  const auto dir = testing::freshTempDir("dir");
  // Written out of order; one colour image (read as grey), one non-image file to be ignored.
  ASSERT_TRUE(cv::imwrite((dir / "b_002.png").string(), level(20)));
  ASSERT_TRUE(cv::imwrite((dir / "a_001.png").string(), level(10)));
  ASSERT_TRUE(
      cv::imwrite((dir / "c_003.bmp").string(), cv::Mat(24, 32, CV_8UC3, cv::Scalar(30, 30, 30))));
  std::ofstream(dir / "notes.txt") << "not an image";

  FileCamera camera({dir, true});
  ASSERT_EQ(camera.sequence().size(), 3u);
  const int expected[] = {10, 20, 30, 10, 20};
  auto previous = std::chrono::steady_clock::time_point{};
  for (int i = 0; i < 5; ++i) {
    const GrabResult r = camera.grab(milliseconds(10));
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_EQ(r.image.type(), CV_8UC1);
    EXPECT_EQ(r.image.at<unsigned char>(0, 0), expected[i]) << "grab " << i;
    EXPECT_GE(r.timestamp, previous);
    previous = r.timestamp;
  }
}

TEST(FileCamera, DirectoryWithoutLoopEndsWithAnError) {
  const auto dir = testing::freshTempDir("noloop");
  ASSERT_TRUE(cv::imwrite((dir / "only.png").string(), level(50)));
  FileCamera camera({dir, false});
  EXPECT_TRUE(camera.grab(milliseconds(10)).ok());
  const GrabResult r = camera.grab(milliseconds(10));
  EXPECT_EQ(r.status, GrabStatus::kError);
  EXPECT_NE(r.message.find("end of image sequence"), std::string::npos) << r.message;
}

TEST(FileCamera, UnloadableImageIsAnErrorStatusNamingTheFileAndTheNextOneStillLoads) {
  const auto dir = testing::freshTempDir("broken");
  ASSERT_TRUE(cv::imwrite((dir / "1_good.png").string(), level(10)));
  std::ofstream(dir / "2_broken.png") << "this is no PNG";
  ASSERT_TRUE(cv::imwrite((dir / "3_good.png").string(), level(30)));

  FileCamera camera({dir, true});
  EXPECT_TRUE(camera.grab(milliseconds(10)).ok());
  const GrabResult bad = camera.grab(milliseconds(10));
  EXPECT_EQ(bad.status, GrabStatus::kError);
  EXPECT_NE(bad.message.find("2_broken.png"), std::string::npos) << bad.message;
  EXPECT_TRUE(bad.image.empty());
  const GrabResult next = camera.grab(milliseconds(10));
  ASSERT_TRUE(next.ok()) << next.message;
  EXPECT_EQ(next.image.at<unsigned char>(0, 0), 30);
  EXPECT_EQ(next.frame_counter, 2u);  // counts delivered frames only
}

TEST(FileCamera, SetupErrorsThrowInputErrorWithThePath) {
  const auto dir = testing::freshTempDir("setup");
  try {
    FileCamera camera({dir / "missing.png", true});
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos) << e.what();
    EXPECT_EQ(e.key(), "file.path");
  }
  std::ofstream(dir / "readme.txt") << "no images here";
  EXPECT_THROW(FileCamera({dir, true}), InputError);
  EXPECT_THROW(FileCamera({"", true}), InputError);
}

}  // namespace
}  // namespace pickcell::camera
