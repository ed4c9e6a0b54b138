// image_io's checks of a file's container before OpenCV decodes it. libpng, libjpeg and some
// OpenCV decoders print to stderr when a file is damaged (libpng's default error handler,
// libjpeg's "Premature end of JPEG file", OpenCV 4.6's "imread_(...): can't read header" on
// std::cerr), none of which cv::utils::logging controls; so what would make them talk is found
// here first and reported as an InputError instead.
#pragma once

#include <string>

namespace pickcell::vision::image_io_internal {

enum class Problem { kNone, kUnreadable, kUnsupported };

struct Check {
  Problem problem = Problem::kNone;
  std::string detail;  ///< what is wrong, for the message
};

/// Checks PNG (chunk lengths, CRCs, IHDR first, IEND present), JPEG (start and end-of-image
/// markers), BMP (pixel data inside the file) and TIFF (a sample layout OpenCV decodes). Other
/// formats pass unchecked. For a PNG that passes, `png_pixels_only` gets a copy without the
/// ancillary chunks (colour profiles, text, gamma: OpenCV applies none of them, and they are
/// what libpng warns about).
Check checkContainer(const std::string& bytes, std::string* png_pixels_only);

}  // namespace pickcell::vision::image_io_internal
