// Writing report documents as JSON. A document is an nlohmann::ordered_json, which keeps keys in
// the order they were added; the layout and the number format are the project's own (below), the
// string escaping is nlohmann's.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace pickcell::io {

/// A report document: maps keep insertion order. Floating-point numbers are written in shortest
/// round-trip form, integers as integers.
using Document = nlohmann::ordered_json;

namespace json_write {

/// JSON text, 2-space indented, one key per line; a list of scalars stays on one line
/// ([1, 2, 3]). Ends with a newline. Never throws for bytes that are not valid UTF-8: they become
/// U+FFFD (see quoted()).
std::string toJson(const Document& document);

/// The shortest text that reads back as exactly `value` (std::to_chars: "1", "0.1", "1e-04",
/// "1e+21", "123456789012345680"); -0 is written "0" and a non-finite value "null", JSON having
/// neither. Not nlohmann's dump(), which writes "1.0", "-0.0", "0.0001" and
/// "1.2345678901234568e+17" for those.
std::string numberText(double value);

/// A string literal in double quotes with JSON escapes (\", \\, \n, \t, \r, \b, \f, other control
/// characters as \u00XX; everything else as is), valid as JSON and as a YAML double-quoted scalar.
/// Invalid UTF-8 becomes U+FFFD (nlohmann's error_handler_t::replace), so this never throws.
std::string quoted(const std::string& text);

/// A scalar (null, boolean, number or text) as both writers put it; "" for a list or map.
std::string scalarText(const Document& value);

}  // namespace json_write
}  // namespace pickcell::io
