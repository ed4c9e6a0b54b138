// libFuzzer target: the poses.csv reader of calibration datasets (calibration::parsePosesCsv, the
// function loadDataset and the commissioning capture set read poses with), under every pose
// convention. Input: the text of a poses.csv. Beside the sanitizers it checks that bad input
// only ever ends in pickcell::InputError (any other exception escaping is a finding), and that a
// file that is accepted gives one finite, rigid flange pose per record, each with its line.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string_view>
#include <typeinfo>
#include <vector>

#include "calibration/dataset.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"

namespace {

void check(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_dataset: check failed: %s\n", what);
  std::abort();
}

void checkAccepted(const std::vector<pickcell::calibration::DatasetEntry>& entries,
                   std::string_view text) {
  check(!entries.empty(), "a dataset accepted with no sample");
  int previous_line = 0;
  for (const auto& e : entries) {
    check(e.line > previous_line, "entries out of line order");
    previous_line = e.line;
    check(!e.image_text.empty() && !e.image.empty(), "an entry without an image");
    check(e.base_T_flange.matrix().allFinite(), "a flange pose that is not finite");
    const auto r = e.base_T_flange.linear();
    check((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
              r.determinant() > 0,
          "a flange rotation that is not a rotation");
  }
  const auto newlines = static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  check(previous_line <= newlines + 1, "a line number past the end of the file");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (const auto convention : pickcell::geometry::allPoseConventions()) {
    try {
      checkAccepted(pickcell::calibration::parsePosesCsv(text, "poses.csv", convention,
                                                         "/nonexistent/images"),
                    text);
    } catch (const pickcell::InputError&) {
      // The documented outcome for bad input.
    } catch (const std::exception& e) {
      std::fprintf(stderr, "fuzz_dataset: %s escaped as %s\n", e.what(), typeid(e).name());
      std::abort();
    }
  }
  return 0;
}
