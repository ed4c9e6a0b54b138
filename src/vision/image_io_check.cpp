#include <array>
#include <cstdint>

#include <zlib.h>

#include "vision/image_io.hpp"
#include "vision/image_io_internal.hpp"

namespace pickcell::vision::image_io_internal {
namespace {

// PNG's chunk CRC is zlib's CRC-32 (ISO 3309) over the chunk's type and data.
std::uint32_t chunkCrc(const std::string& bytes, std::size_t begin, std::size_t length) {
  return static_cast<std::uint32_t>(
      ::crc32(::crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(bytes.data() + begin),
              static_cast<uInt>(length)));
}

std::uint32_t byteAt(const std::string& b, std::size_t i) {
  return static_cast<unsigned char>(b[i]);
}
std::uint32_t bigEndian32(const std::string& b, std::size_t i) {
  return byteAt(b, i) << 24 | byteAt(b, i + 1) << 16 | byteAt(b, i + 2) << 8 | byteAt(b, i + 3);
}
std::uint32_t little32(const std::string& b, std::size_t i) {
  return byteAt(b, i) | byteAt(b, i + 1) << 8 | byteAt(b, i + 2) << 16 | byteAt(b, i + 3) << 24;
}

Check unreadable(std::string detail) { return {Problem::kUnreadable, std::move(detail)}; }

Check checkPng(const std::string& b, std::string* pixels_only) {
  const std::size_t size = b.size();
  std::string kept = b.substr(0, 8);
  bool first = true;
  for (std::size_t at = 8;;) {
    if (at + 12 > size) {
      return unreadable("truncated PNG: it ends at byte " + std::to_string(size) +
                        " without its IEND chunk");
    }
    const std::uint64_t length = bigEndian32(b, at);
    const std::string type = b.substr(at + 4, 4);
    if (at + 12 + length > size) {
      return unreadable("truncated PNG: chunk " + type + " at byte " + std::to_string(at) +
                        " runs past the end of the file (" + std::to_string(size) + " bytes)");
    }
    if (first && type != "IHDR") return unreadable("damaged PNG: IHDR is not the first chunk");
    first = false;
    if (chunkCrc(b, at + 4, length + 4) != bigEndian32(b, at + 8 + length)) {
      return unreadable("damaged PNG: chunk " + type + " at byte " + std::to_string(at) +
                        " fails its CRC check");
    }
    // A lower-case first letter marks an ancillary chunk; tRNS only adds alpha, ignored here.
    const bool critical = (byteAt(b, at + 4) & 0x20u) == 0;
    if (critical) kept.append(b, at, 12 + length);
    if (type == "IEND") break;
    at += 12 + length;
  }
  *pixels_only = std::move(kept);
  return {};
}

Check checkJpeg(const std::string& b) {
  const std::size_t scan = b.find("\xFF\xDA", 2);
  // In entropy-coded data 0xFF is always followed by 0x00 or a restart marker, so an FF D9
  // after the first scan header is the end-of-image marker.
  if (scan == std::string::npos || b.rfind("\xFF\xD9") == std::string::npos ||
      b.rfind("\xFF\xD9") < scan) {
    return unreadable("truncated JPEG: no end-of-image marker after the image data");
  }
  return {};
}

Check checkBmp(const std::string& b) {
  if (b.size() < 34) return unreadable("truncated BMP: the headers are incomplete");
  const std::uint64_t offset = little32(b, 10);
  const auto width = static_cast<std::int32_t>(little32(b, 18));
  const auto height = static_cast<std::int32_t>(little32(b, 22));
  const std::uint32_t bits = byteAt(b, 28) | byteAt(b, 29) << 8;
  const std::uint32_t compression = little32(b, 30);
  if (compression != 0 && compression != 3) return {};  // run-length coded: size unknown here
  const std::uint64_t row = (static_cast<std::uint64_t>(width < 0 ? -std::int64_t{width} : width) *
                                 bits + 31) / 32 * 4;
  const std::uint64_t rows = height < 0 ? -std::int64_t{height} : height;
  if (offset + row * rows > b.size()) {
    return unreadable("truncated BMP: " + std::to_string(offset + row * rows) +
                      " bytes expected, the file has " + std::to_string(b.size()));
  }
  return {};
}

struct TiffReader {
  const std::string& b;
  bool little;
  std::uint32_t u16(std::size_t i) const {
    return little ? byteAt(b, i) | byteAt(b, i + 1) << 8 : byteAt(b, i) << 8 | byteAt(b, i + 1);
  }
  std::uint32_t u32(std::size_t i) const { return little ? little32(b, i) : bigEndian32(b, i); }
};

// The first value of a SHORT or LONG entry (inline when it fits in 4 bytes).
std::uint32_t tiffValue(const TiffReader& r, std::size_t entry) {
  const std::uint32_t type = r.u16(entry + 2);
  const std::uint32_t count = r.u32(entry + 4);
  const std::size_t size = type == 3 ? 2 : 4;
  std::size_t at = entry + 8;
  if (count * size > 4) at = r.u32(entry + 8);
  if (at + size > r.b.size()) return 0;
  return type == 3 ? r.u16(at) : r.u32(at);
}

Check checkTiff(const std::string& b) {
  const TiffReader r{b, b[0] == 'I'};
  const std::size_t ifd = r.u32(4);
  if (ifd + 2 > b.size()) return unreadable("truncated TIFF: its first directory is missing");
  const std::uint32_t entries = r.u16(ifd);
  if (ifd + 2 + entries * 12u > b.size()) return unreadable("truncated TIFF directory");
  std::uint32_t channels = 1, bits = 1, format = 1;  // TIFF's defaults
  for (std::uint32_t k = 0; k < entries; ++k) {
    const std::size_t entry = ifd + 2 + k * 12u;
    const std::uint32_t tag = r.u16(entry);
    if (tag == 258) bits = tiffValue(r, entry);
    if (tag == 277) channels = tiffValue(r, entry);
    if (tag == 339) format = tiffValue(r, entry);
  }
  // OpenCV 4.6 throws (and prints) for these; float needs 1, 3 or 4 channels of 32 or 64 bits.
  const bool is_float = format == 3;
  const bool bad_float = is_float && ((bits != 32 && bits != 64) ||
                                      (channels != 1 && channels != 3 && channels != 4));
  if (format == 2 || format > 3 || bad_float) {
    return {Problem::kUnsupported,
            layoutText(static_cast<int>(bits), is_float, format == 2, static_cast<int>(channels))};
  }
  return {};
}

}  // namespace

Check checkContainer(const std::string& bytes, std::string* png_pixels_only) {
  if (bytes.size() >= 8 && bytes.compare(0, 8, "\x89PNG\r\n\x1A\n") == 0) {
    return checkPng(bytes, png_pixels_only);
  }
  if (bytes.size() >= 3 && bytes.compare(0, 3, "\xFF\xD8\xFF") == 0) return checkJpeg(bytes);
  if (bytes.size() >= 2 && bytes.compare(0, 2, "BM") == 0) return checkBmp(bytes);
  if (bytes.size() >= 8 &&
      (bytes.compare(0, 4, std::string("II*\0", 4)) == 0 ||
       bytes.compare(0, 4, std::string("MM\0*", 4)) == 0)) {
    return checkTiff(bytes);
  }
  return {};
}

}  // namespace pickcell::vision::image_io_internal
