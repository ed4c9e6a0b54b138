// The status page served at "/": one self-contained HTML document (CSS and a small script
// inline, no framework, no build step) that polls /status.json every second and fills itself
// in. Made to be read on a phone at the cell: one column below 600 px.
//
// For tests and tools the script leaves marks in the DOM: body[data-updates] counts the
// renders, body[data-online] is "1" while /status.json answers; each count row carries
// data-result and data-count; the last image carries data-natural-width/-height once loaded.
#pragma once

#include <string_view>

namespace pickcell::service {

std::string_view statusPageHtml();

/// The page's Content-Security-Policy: its inline script and style, images and fetches from
/// this server only.
const char* statusPageContentSecurityPolicy();

}  // namespace pickcell::service
