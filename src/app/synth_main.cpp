// pickcell-synth: writes a synthetic cell's calibration and validation datasets with known truth.
#include <algorithm>
#include <charconv>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <iostream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/command_line.hpp"
#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "sim/render.hpp"
#include "sim/synth_cell.hpp"
#include "vision/target.hpp"

namespace {

using pickcell::io::CommandSpec;
using pickcell::io::ParsedArgs;
using pickcell::io::UsageError;
using pickcell::sim::SceneConfig;

const CommandSpec& spec() {
  static const CommandSpec spec{
      "pickcell-synth",
      {"--out DIR [OPTION]..."},
      "Writes DIR/calibration/ and DIR/validation/ (pickcell dataset directories with\n"
      "PNG images) and DIR/truth.yaml for a simulated cell with known ground truth. The\n"
      "same seed and options give the same files.\n",
      {},
      {{"out", "DIR", "output directory (required)"},
       {"samples", "N", "calibration samples (default 168)"},
       {"validation", "N", "validation samples, recorded with exact poses (default 20)"},
       {"seed", "S", "random seed; same seed and options, same files (default 1)"},
       {"outliers", "N",
        "gross pose outliers among the calibration samples (default 3, or a third of --samples "
        "when that is fewer)"},
       {"robot-noise-mm", "X", "robot translation noise, 1 sigma per axis (default 0.1)"},
       {"robot-noise-deg", "X", "robot rotation noise, 1 sigma per axis (default 0.02)"},
       {"image-noise", "X", "image noise, grey levels 1 sigma (default 2)"},
       {"blur", "X", "optical blur sigma, pixels (default 0.6)"},
       {"width", "N", "image width; the focal length scales with it (default 1920)"},
       {"height", "N", "image height (default 1200)"},
       {"light-on-dark", "", "light circles on a dark board"},
       {"target", "FILE", "the board, a target.yaml (default 9 x 7 asymmetric circles, 20 mm)"},
       {"k1", "X", "the true lens's radial distortion k1 in [-1, 1] (default k1=-0.1)"},
       {"distance-mm", "X", "working distance camera to board (default 1000)"},
       {"mount", "M", "eye_to_hand or eye_in_hand (default eye_to_hand)"},
       {"threads", "N", "image workers, 0 = all cores (default 0)"},
       {"force", "",
        "replace DIR as a whole when it holds an earlier set (its truth.yaml); without it DIR "
        "must be new or empty"}},
      {},
      {{"0", "the datasets were written"},
       {"1", "they could not be written (the message says why)"},
       {"2", "usage or input error (the message names the option, or the file and key)"}}};
  return spec;
}

std::uint64_t seedOf(const ParsedArgs& parsed, std::uint64_t fallback) {
  const auto text = parsed.value("seed");
  if (!text) return fallback;
  std::uint64_t seed = 0;
  const auto result = std::from_chars(text->data(), text->data() + text->size(), seed);
  if (text->empty() || result.ec != std::errc() || result.ptr != text->data() + text->size()) {
    throw UsageError(parsed.command,
                     "--seed is '" + *text + "', expected an integer 0..18446744073709551615");
  }
  return seed;
}

pickcell::geometry::Mount mountOf(const ParsedArgs& parsed) {
  const std::string text = parsed.value("mount").value_or("eye_to_hand");
  if (text == "eye_to_hand") return pickcell::geometry::Mount::kEyeToHand;
  if (text == "eye_in_hand") return pickcell::geometry::Mount::kEyeInHand;
  throw UsageError(parsed.command,
                   "--mount is '" + text + "', expected eye_to_hand or eye_in_hand");
}

struct Arguments {
  std::string out;
  SceneConfig config;
  int threads = 0;
  bool force = false;
};

int integerOf(const ParsedArgs& parsed, const std::string& name, int fallback, int min, int max) {
  return static_cast<int>(parsed.integer(name, min, max).value_or(fallback));
}

std::string shortText(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

double numberOf(const ParsedArgs& parsed, const std::string& name, double fallback, double min,
                double max) {
  const std::string expected = max == std::numeric_limits<double>::max()
                                   ? "a number >= " + shortText(min)
                                   : "a number in " + shortText(min) + ".." + shortText(max);
  return parsed.number(name, min, max, expected).value_or(fallback);
}

// The board of --target FILE, refused at once when the renderer cannot draw it.
pickcell::vision::TargetSpec targetOf(const ParsedArgs& parsed, const std::string& file,
                                      const pickcell::sim::RenderOptions& render) {
  const pickcell::vision::TargetSpec target = pickcell::vision::loadTargetFile(file);
  try {
    (void)pickcell::sim::boardRectangle(target, render);
  } catch (const std::invalid_argument& e) {
    throw UsageError(parsed.command, "--target " + file + ": " + e.what());
  }
  return target;
}

Arguments argumentsOf(const ParsedArgs& parsed) {
  constexpr double kAny = std::numeric_limits<double>::max();
  if (!parsed.positional.empty()) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[0] + "'");
  }
  Arguments args;
  args.out = parsed.value("out").value_or("");
  if (args.out.empty()) throw UsageError(parsed.command, "--out DIR is required");
  SceneConfig& c = args.config;
  c.calibration_samples = integerOf(parsed, "samples", c.calibration_samples, 1, 100000);
  c.validation_samples = integerOf(parsed, "validation", c.validation_samples, 0, 100000);
  c.seed = seedOf(parsed, c.seed);
  // The default follows --samples: never more than a third of them are outliers.
  c.outliers =
      integerOf(parsed, "outliers", std::min(c.outliers, c.calibration_samples / 3), 0, 100000);
  if (c.outliers > c.calibration_samples) {
    throw UsageError(parsed.command, "--outliers is " + std::to_string(c.outliers) +
                                         ", expected at most --samples (" +
                                         std::to_string(c.calibration_samples) + ")");
  }
  c.robot_noise_mm = numberOf(parsed, "robot-noise-mm", c.robot_noise_mm, 0, kAny);
  c.robot_noise_deg = numberOf(parsed, "robot-noise-deg", c.robot_noise_deg, 0, kAny);
  c.render.noise_sigma = numberOf(parsed, "image-noise", c.render.noise_sigma, 0, kAny);
  c.render.blur_sigma_px = numberOf(parsed, "blur", c.render.blur_sigma_px, 0, kAny);
  c.render.light_on_dark = c.render.light_on_dark || parsed.flag("light-on-dark");
  if (const auto target = parsed.value("target")) c.target = targetOf(parsed, *target, c.render);
  c.true_camera.distortion[0] = numberOf(parsed, "k1", c.true_camera.distortion[0], -1, 1);
  c.working_distance_mm = numberOf(parsed, "distance-mm", c.working_distance_mm, 1, kAny);
  c.mount = mountOf(parsed);
  args.threads = integerOf(parsed, "threads", 0, 0, 256);
  args.force = parsed.flag("force");
  const auto width = parsed.integer("width", 16, 20000);
  const auto height = parsed.integer("height", 16, 20000);
  if (width || height) {
    pickcell::sim::setImageSize(c, static_cast<int>(width.value_or(c.true_camera.width)),
                                static_cast<int>(height.value_or(c.true_camera.height)));
  }
  return args;
}

int writeCell(const Arguments& args) {
  try {
    const auto start = std::chrono::steady_clock::now();
    const auto cell = pickcell::sim::generateCell(args.config);
    pickcell::sim::WriteOptions options;
    options.threads = args.threads;
    options.replace = args.force;
    pickcell::sim::writeDataset(cell, args.out, options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const std::size_t outliers = cell.outlier_indices.size();
    std::printf("wrote %zu calibration and %zu validation samples (%s) to %s in %.1f s\n",
                cell.calibration.size(), cell.validation.size(),
                pickcell::io::countText(outliers, "outlier").c_str(), args.out.c_str(), seconds);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "pickcell-synth: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pickcell-synth: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Arguments args;
  try {
    const ParsedArgs parsed =
        pickcell::io::parseArgs(spec(), std::vector<std::string>(argv + 1, argv + argc));
    if (pickcell::io::answerHelpOrVersion(spec(), parsed, PICKCELL_VERSION, std::cout)) return 0;
    args = argumentsOf(parsed);
    pickcell::sim::checkDatasetOutput(args.out, args.force);  // before the rendering, not after
  } catch (const UsageError& e) {
    std::cerr << pickcell::io::usageErrorText(e);
    return pickcell::io::kExitUsage;
  } catch (const pickcell::InputError& e) {
    std::cerr << "pickcell-synth: error: " << e.what() << "\n";
    return pickcell::io::kExitUsage;
  } catch (const std::invalid_argument& e) {  // an impossible combination (setImageSize)
    std::cerr << "pickcell-synth: error: " << e.what() << "\n";
    return pickcell::io::kExitUsage;
  }
  std::cout.flush();
  return writeCell(args);
}
