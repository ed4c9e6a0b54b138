// A count with its noun in the right number, for messages: "1 image", "3 images".
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace pickcell::io {

/// `noun` must take a plain -s plural (sample, image, outlier, corner, ...).
inline std::string countText(std::size_t n, std::string_view noun) {
  return std::to_string(n) + " " + std::string(noun) + (n == 1 ? "" : "s");
}

}  // namespace pickcell::io
