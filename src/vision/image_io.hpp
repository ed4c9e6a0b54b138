// Reading the images users have into what the detector takes: an 8-bit single-channel cv::Mat.
//
// Accepted: PNG, BMP, TIFF, JPEG (and the other formats OpenCV decodes), 8- or 16-bit unsigned
// or 32/64-bit float samples, grey or colour (colour and grey+alpha become grey, alpha is
// ignored; a JPEG's EXIF orientation is applied, as cv::imread does).
// - 16 bit: scaled by the image's own min..max to 0..255. A 12-bit camera image stored in 16 bit
//   uses 0..4095 (or 0..65520 when the bits are MSB-aligned); >>8 would leave it 16 grey levels
//   (or all of them), the range keeps the full 8-bit contrast whichever way the bits sit.
// - float: scaled by the finite min..max to 0..255; NaN and +-inf pixels become 0. An image
//   without one finite pixel is refused.
//
// Errors are pickcell::InputError naming the path: a missing file; a file OpenCV cannot decode
// ("not a readable image (...)"), including a PNG or JPEG that ends early; a sample layout that
// is not supported, named ("64-bit float, 2 channels") with what is. Nothing is printed: the
// codec libraries' own stderr lines are kept out (see image_io.cpp).
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

namespace pickcell::vision {

/// The whole file. Throws pickcell::InputError naming `path` when it does not exist, is a
/// directory or cannot be read.
std::string readImageFile(const std::filesystem::path& path);

/// Decodes `bytes` (the content of `path`, which only names it in messages) to 8-bit grey.
/// Throws pickcell::InputError as described above.
cv::Mat decodeGrayImage(const std::string& bytes, const std::filesystem::path& path);

/// readImageFile() then decodeGrayImage().
cv::Mat loadGrayImage(const std::filesystem::path& path);

/// How hard PNG encoding works. kFast: zlib level 1, a fifth of the default's time for a few
/// percent more bytes. kFastHuffman: level 1 with Huffman coding only, faster and smaller on
/// camera frames (sensor noise leaves little for string matching). kSmall: level 6, for files
/// kept long and read over a network (reports).
enum class PngEffort { kFast, kFastHuffman, kSmall };

/// The PNG file of `image` (8-bit, 1 or 3 channels); empty when it cannot be encoded.
std::string encodePng(const cv::Mat& image, PngEffort effort);

/// A sample layout in words: "8-bit unsigned, 1 channel", "64-bit float, 2 channels".
std::string layoutText(int depth_bits, bool is_float, bool is_signed, int channels);

}  // namespace pickcell::vision
