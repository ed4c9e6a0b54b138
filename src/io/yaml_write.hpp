// Writing report documents as YAML (the calibration file). Scalars are written as in JSON (texts
// double-quoted with JSON escapes, numbers in shortest round-trip form, non-finite numbers null),
// which YAML reads the same way; keys are written as they are (the documents use plain names).
#pragma once

#include <string>

#include "io/json_write.hpp"

namespace pickcell::io::yaml_write {

/// YAML text. The first `block_levels` levels (the document itself is the first) are written as
/// blocks, one key or list item per line; containers nested deeper go on one line in flow style
/// ({a: 1, b: [1, 2]}). Lists of scalars and empty containers always go on one line. The
/// calibration file uses 2:
///   camera:
///     fx: 600
///     distortion: [0, 0, 0, 0, 0]
///   samples:
///     - {image: "a.png", status: "used"}
std::string toYaml(const Document& document, int block_levels);

}  // namespace pickcell::io::yaml_write
