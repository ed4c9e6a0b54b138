// The image loader on real files of every kind it accepts or refuses, written with cv::imwrite
// (or by hand where imwrite cannot make them), and a real camera image (ViSP's chessboard) stored
// as a 12-bit image in 16 bit and as float, which must still be detected at the same points.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "io/errors.hpp"
#include "support/temp_dir.hpp"
#include "vision/detector.hpp"
#include "vision/image_io.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using testing::TempDir;

cv::Mat gradient8(int rows = 48, int cols = 64) {
  cv::Mat m(rows, cols, CV_8UC1);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>((r * 5 + c * 3) % 256);
  }
  return m;
}

double maxDifference(const cv::Mat& a, const cv::Mat& b) {
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.type(), CV_8UC1);
  if (a.size() != b.size()) return 1e9;
  cv::Mat d;
  cv::absdiff(a, b, d);
  double high = 0;
  cv::minMaxLoc(d, nullptr, &high);
  return high;
}

// The loader's error for `path`, with what it printed on stderr (must be nothing).
std::string loadError(const std::string& path, std::string* printed) {
  ::testing::internal::CaptureStderr();
  std::string message;
  try {
    loadGrayImage(path);
  } catch (const InputError& e) {
    message = e.what();
  }
  *printed = ::testing::internal::GetCapturedStderr();
  return message;
}

void writeBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string fileBytes(const std::string& path) { return readImageFile(path); }

// A little-endian uncompressed TIFF with `channels` samples of `bits` in format `format`
// (1 unsigned, 2 signed, 3 float): cv::imwrite cannot write 2 channels.
std::string handTiff(int width, int height, int channels, int bits, int format) {
  std::string out("II*\0", 4);
  const auto u16 = [&](std::uint32_t v) { out += char(v & 0xFF); out += char(v >> 8 & 0xFF); };
  const auto u32 = [&](std::uint32_t v) { u16(v & 0xFFFF); u16(v >> 16); };
  const std::uint32_t data_size = std::uint32_t(width * height * channels * bits / 8);
  const int entries = 10;
  const std::uint32_t data_at = 8 + 2 + entries * 12 + 4;
  u32(8);
  u16(entries);
  const auto entry = [&](std::uint32_t tag, std::uint32_t type, std::uint32_t count,
                         std::uint32_t value) {
    u16(tag);
    u16(type);
    u32(count);
    if (type == 3) {
      u16(value);
      u16(count == 2 ? value : 0);  // two SHORTs fit inline
    } else {
      u32(value);
    }
  };
  entry(256, 4, 1, std::uint32_t(width));
  entry(257, 4, 1, std::uint32_t(height));
  entry(258, 3, std::uint32_t(channels), std::uint32_t(bits));
  entry(259, 3, 1, 1);
  entry(262, 3, 1, 1);
  entry(273, 4, 1, data_at);
  entry(277, 3, 1, std::uint32_t(channels));
  entry(278, 4, 1, std::uint32_t(height));
  entry(279, 4, 1, data_size);
  entry(339, 3, std::uint32_t(channels), std::uint32_t(format));
  u32(0);
  out += std::string(data_size, '\0');
  return out;
}

TEST(ImageIo, EightBitFormatsReadAsTheyAre) {
  TempDir dir;
  const cv::Mat gray = gradient8();
  for (const char* name : {"g.png", "g.bmp", "g.tif"}) {
    const std::string path = (dir / name).string();
    ASSERT_TRUE(cv::imwrite(path, gray));
    EXPECT_EQ(maxDifference(loadGrayImage(path), gray), 0) << name;
  }
  const std::string jpeg = (dir / "g.jpg").string();
  ASSERT_TRUE(cv::imwrite(jpeg, gray, {cv::IMWRITE_JPEG_QUALITY, 100}));
  EXPECT_LE(maxDifference(loadGrayImage(jpeg), gray), 3);  // lossy, but grey as written
}

TEST(ImageIo, ColourBecomesGrey) {
  TempDir dir;
  cv::Mat colour(40, 50, CV_8UC3);
  cv::randu(colour, 0, 255);
  cv::Mat expected;
  cv::cvtColor(colour, expected, cv::COLOR_BGR2GRAY);
  for (const char* name : {"c.png", "c.bmp", "c.tif"}) {
    const std::string path = (dir / name).string();
    ASSERT_TRUE(cv::imwrite(path, colour));
    EXPECT_EQ(maxDifference(loadGrayImage(path), expected), 0) << name;
  }
  cv::Mat with_alpha;
  cv::cvtColor(colour, with_alpha, cv::COLOR_BGR2BGRA);
  const std::string path = (dir / "a.png").string();
  ASSERT_TRUE(cv::imwrite(path, with_alpha));
  EXPECT_EQ(maxDifference(loadGrayImage(path), expected), 0);
}

TEST(ImageIo, SixteenBitIsScaledByItsRange) {
  TempDir dir;
  const cv::Mat gray = gradient8();
  // A 12-bit camera image in 16 bit: 100 + 15 * g spans 100..3925.
  cv::Mat twelve;
  gray.convertTo(twelve, CV_16U, 15, 100);
  double low = 0, high = 0;
  cv::minMaxLoc(gray, &low, &high);
  cv::Mat expected;
  gray.convertTo(expected, CV_8U, 255 / (high - low), -low * 255 / (high - low));
  for (const char* name : {"t.png", "t.tif"}) {
    const std::string path = (dir / name).string();
    ASSERT_TRUE(cv::imwrite(path, twelve));
    EXPECT_LE(maxDifference(loadGrayImage(path), expected), 1) << name;
  }
  cv::Mat colour16;
  cv::cvtColor(twelve, colour16, cv::COLOR_GRAY2BGR);
  const std::string path = (dir / "c16.png").string();
  ASSERT_TRUE(cv::imwrite(path, colour16));
  EXPECT_LE(maxDifference(loadGrayImage(path), expected), 1);
}

TEST(ImageIo, FloatIsScaledByItsFiniteRangeAndNonFiniteIsBlack) {
  TempDir dir;
  cv::Mat values(20, 30, CV_32FC1);
  for (int r = 0; r < values.rows; ++r) {
    for (int c = 0; c < values.cols; ++c) values.at<float>(r, c) = -2.0f + 0.01f * float(r * 30 + c);
  }
  values.at<float>(3, 4) = std::numeric_limits<float>::quiet_NaN();
  values.at<float>(5, 6) = std::numeric_limits<float>::infinity();
  values.at<float>(7, 8) = -std::numeric_limits<float>::infinity();
  const std::string path = (dir / "f.tif").string();
  ASSERT_TRUE(cv::imwrite(path, values));
  const cv::Mat gray = loadGrayImage(path);
  ASSERT_EQ(gray.type(), CV_8UC1);
  EXPECT_EQ(gray.at<std::uint8_t>(0, 0), 0);      // the finite minimum
  EXPECT_EQ(gray.at<std::uint8_t>(19, 29), 255);  // the finite maximum
  EXPECT_EQ(gray.at<std::uint8_t>(10, 15), std::lround((3.15 / 5.99) * 255));
  for (const auto& [r, c] : {std::pair{3, 4}, {5, 6}, {7, 8}}) {
    EXPECT_EQ(gray.at<std::uint8_t>(r, c), 0) << r << "," << c;
  }
  values.setTo(std::numeric_limits<float>::quiet_NaN());
  ASSERT_TRUE(cv::imwrite(path, values));
  std::string printed;
  EXPECT_NE(loadError(path, &printed).find("without a single finite pixel"), std::string::npos);
}

TEST(ImageIo, GreyWithAlphaReadsItsGrey) {
  TempDir dir;
  // PAM is the format imwrite does not make with 2 channels but OpenCV reads: grey + alpha.
  std::string pam = "P7\nWIDTH 3\nHEIGHT 2\nDEPTH 2\nMAXVAL 255\nTUPLTYPE GRAYSCALE_ALPHA\nENDHDR\n";
  const std::vector<int> grey = {10, 60, 110, 160, 210, 250};
  for (int g : grey) pam += std::string{char(g), char(255)};
  const std::string path = (dir / "ga.pam").string();
  writeBytes(path, pam);
  const cv::Mat gray = loadGrayImage(path);
  ASSERT_EQ(gray.size(), cv::Size(3, 2));
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(gray.at<std::uint8_t>(i / 3, i % 3), grey[i], 1);
}

TEST(ImageIo, UnsupportedLayoutsAreNamed) {
  TempDir dir;
  std::string printed;
  const std::string two = (dir / "two.tif").string();
  writeBytes(two, handTiff(8, 6, 2, 64, 3));
  std::string message = loadError(two, &printed);
  EXPECT_NE(message.find(two), std::string::npos) << message;
  EXPECT_NE(message.find("64-bit float, 2 channels images are not supported"), std::string::npos)
      << message;
  EXPECT_NE(message.find("supported: 8- or 16-bit unsigned"), std::string::npos) << message;
  EXPECT_EQ(printed, "");

  const std::string signed16 = (dir / "s16.tif").string();
  ASSERT_TRUE(cv::imwrite(signed16, cv::Mat(4, 4, CV_16SC1, cv::Scalar(-3))));
  message = loadError(signed16, &printed);
  EXPECT_NE(message.find("16-bit signed integer, 1 channel"), std::string::npos) << message;
  EXPECT_EQ(printed, "");
}

TEST(ImageIo, BrokenFilesSayWhatAndPrintNothing) {
  TempDir dir;
  const cv::Mat gray = gradient8(200, 300);
  std::string printed;
  const std::string missing = (dir / "missing.png").string();
  EXPECT_EQ(loadError(missing, &printed), missing + ": no such image file");

  const std::string text = (dir / "text.png").string();
  writeBytes(text, "not an image\n");
  EXPECT_NE(loadError(text, &printed).find(text + ": not a readable image (PNG, BMP, TIFF, JPEG"),
            std::string::npos);
  EXPECT_EQ(printed, "");

  struct Case {
    const char* name;
    const char* expected;
  };
  for (const Case& c : {Case{"cut.png", "truncated PNG"}, Case{"cut.jpg", "truncated JPEG"},
                        Case{"cut.bmp", "truncated BMP"}, Case{"cut.tif", "not a readable image"},
                        Case{"cut16.png", "truncated PNG"}}) {
    const std::string path = (dir / c.name).string();
    cv::Mat image = gray;
    if (std::string(c.name) == "cut16.png") gray.convertTo(image, CV_16U, 256);
    ASSERT_TRUE(cv::imwrite(path, image));
    const std::string whole = fileBytes(path);
    writeBytes(path, whole.substr(0, whole.size() / 2));
    const std::string message = loadError(path, &printed);
    EXPECT_NE(message.find(path + ": not a readable image"), std::string::npos) << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << message;
    EXPECT_EQ(printed, "") << c.name;
  }
  // One flipped bit inside the pixel data: the chunk's CRC says so before libpng would.
  const std::string flipped = (dir / "flip.png").string();
  ASSERT_TRUE(cv::imwrite(flipped, gray));
  std::string bytes = fileBytes(flipped);
  bytes[bytes.size() / 2] = char(bytes[bytes.size() / 2] ^ 0x10);
  writeBytes(flipped, bytes);
  EXPECT_NE(loadError(flipped, &printed).find("fails its CRC check"), std::string::npos);
  EXPECT_EQ(printed, "");
}

TEST(ImageIo, PngTextAndProfileChunksAreIgnored) {
  TempDir dir;
  const cv::Mat gray = gradient8();
  const std::string path = (dir / "g.png").string();
  ASSERT_TRUE(cv::imwrite(path, gray));
  std::string bytes = fileBytes(path);
  // An iCCP chunk with a broken profile after IHDR (8 + 25 bytes): libpng would warn on it.
  const std::string body = std::string("iCCP") + "icc" + std::string(1, '\0') + '\0' + "garbage";
  std::string chunk;
  const std::uint32_t length = std::uint32_t(body.size() - 4);
  for (int s = 24; s >= 0; s -= 8) chunk += char(length >> s & 0xFF);
  chunk += body;
  std::uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char ch : body) {
    crc ^= ch;
    for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
  }
  crc ^= 0xFFFFFFFFu;
  for (int s = 24; s >= 0; s -= 8) chunk += char(crc >> s & 0xFF);
  bytes.insert(33, chunk);
  writeBytes(path, bytes);
  ::testing::internal::CaptureStderr();
  const cv::Mat back = loadGrayImage(path);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(maxDifference(back, gray), 0);
}

// The reason for range scaling: a real chessboard image stored as 12 bits in 16 is found at the
// same corners as the 8-bit original; >>8 would keep only 16 grey levels of it.
TEST(ImageIo, TwelveBitAndFloatCameraImagesDetectLikeTheOriginal) {
  TempDir dir;
  TargetSpec board;
  board.type = TargetType::kChessboard;
  board.rows = 6;
  board.cols = 9;
  board.spacing_mm = 23.6;
  const std::string original = PICKCELL_DATA_DIR "/visp/data-eye-in-hand/franka_image-1.png";
  const cv::Mat gray = loadGrayImage(original);
  const Detection reference = detectTarget(gray, board);
  ASSERT_TRUE(reference.found) << reference.failure;

  cv::Mat twelve, floating;
  gray.convertTo(twelve, CV_16U, 16, 8);  // 8..4088: 12 significant bits
  gray.convertTo(floating, CV_32F, 1.0 / 255);
  const std::string png16 = (dir / "twelve.png").string();
  const std::string tif32 = (dir / "float.tif").string();
  ASSERT_TRUE(cv::imwrite(png16, twelve));
  ASSERT_TRUE(cv::imwrite(tif32, floating));
  for (const std::string& path : {png16, tif32}) {
    const Detection d = detectTarget(loadGrayImage(path), board);
    ASSERT_TRUE(d.found) << path << ": " << d.failure;
    ASSERT_EQ(d.image_points.size(), reference.image_points.size());
    double worst = 0;
    for (std::size_t i = 0; i < d.image_points.size(); ++i) {
      worst = std::max(worst, (d.image_points[i] - reference.image_points[i]).norm());
    }
    std::printf("[ report ] %s: corners within %.4f px of the 8-bit original\n", path.c_str(), worst);
    EXPECT_LT(worst, 0.05) << path;
  }
  cv::Mat shifted;
  twelve.convertTo(shifted, CV_8U, 1.0 / 256);
  double levels = 0;
  cv::minMaxLoc(shifted, nullptr, &levels);
  std::printf("[ report ] the same image >> 8 spans 0..%.0f; detection %s\n", levels,
              detectTarget(shifted, board).found ? "still finds it" : "fails");
  EXPECT_LE(levels, 16);
}

}  // namespace
}  // namespace pickcell::vision
