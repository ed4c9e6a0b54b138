// pickcell-synth: writes a synthetic cell's calibration and validation datasets with known truth.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "io/errors.hpp"
#include "sim/synth_cell.hpp"
#include "vision/target.hpp"

namespace {

using pickcell::sim::SceneConfig;

constexpr const char* kUsage =
    "usage: pickcell-synth --out DIR [options]\n"
    "Writes DIR/calibration/ and DIR/validation/ (pickcell dataset directories with PNG images)\n"
    "and DIR/truth.yaml for a simulated eye-to-hand cell with known ground truth.\n"
    "\n"
    "options (defaults in brackets):\n"
    "  --out DIR               output directory (required)\n"
    "  --samples N             calibration samples [168]\n"
    "  --validation N          validation samples, recorded with exact poses [20]\n"
    "  --seed S                random seed; same seed and options, same files [1]\n"
    "  --outliers N            gross pose outliers among the calibration samples [3]\n"
    "  --robot-noise-mm X      robot translation noise, 1 sigma per axis [0.1]\n"
    "  --robot-noise-deg X     robot rotation noise, 1 sigma per axis [0.02]\n"
    "  --image-noise X         image noise, grey levels 1 sigma [2]\n"
    "  --blur X                optical blur sigma, pixels [0.6]\n"
    "  --width N, --height N   image size; focal length scales with the width [1920 x 1200]\n"
    "  --light-on-dark         light circles on a dark board\n"
    "  --target FILE           the board (a target.yaml) [9 x 7 asymmetric circles, 20 mm]\n"
    "  --k1 X                  the true lens's radial distortion k1, -1..1 [-0.1]\n"
    "  --distance-mm X         working distance camera to board [1000]\n"
    "  --mount M               eye_to_hand or eye_in_hand [eye_to_hand]\n"
    "  --threads N             image workers, 0 = all cores [0]\n"
    "  --help                  this text\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

long long parseInteger(const std::string& option, const std::string& text, long long min,
                       long long max) {
  std::size_t used = 0;
  long long value = 0;
  try {
    value = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || value < min || value > max) {
    throw UsageError(option + " expects an integer in [" + std::to_string(min) + ", " +
                     std::to_string(max) + "], got '" + text + "'");
  }
  return value;
}

double parseNumber(const std::string& option, const std::string& text, double min) {
  std::size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || !std::isfinite(value) || value < min) {
    throw UsageError(option + " expects a number >= " + std::to_string(min) + ", got '" + text +
                     "'");
  }
  return value;
}

std::uint64_t parseSeed(const std::string& text) {
  if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) {
    throw UsageError("--seed expects a non-negative integer, got '" + text + "'");
  }
  try {
    return std::stoull(text);
  } catch (const std::exception&) {
    throw UsageError("--seed expects an integer below 2^64, got '" + text + "'");
  }
}

pickcell::geometry::Mount parseMount(const std::string& text) {
  if (text == "eye_to_hand") return pickcell::geometry::Mount::kEyeToHand;
  if (text == "eye_in_hand") return pickcell::geometry::Mount::kEyeInHand;
  throw UsageError("--mount expects eye_to_hand or eye_in_hand, got '" + text + "'");
}

struct Arguments {
  std::string out;
  SceneConfig config;
  int threads = 0;
  bool help = false;
};

Arguments parseArguments(int argc, char** argv) {
  Arguments args;
  std::optional<int> width;
  std::optional<int> height;
  for (int i = 1; i < argc; ++i) {
    std::string option = argv[i];
    std::optional<std::string> inline_value;
    if (const auto eq = option.find('='); option.rfind("--", 0) == 0 && eq != std::string::npos) {
      inline_value = option.substr(eq + 1);
      option = option.substr(0, eq);
    }
    auto value = [&]() -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= argc) throw UsageError(option + " expects a value");
      return argv[++i];
    };
    SceneConfig& c = args.config;
    if (option == "--help" || option == "-h") {
      args.help = true;
    } else if (option == "--out") {
      args.out = value();
      if (args.out.empty()) throw UsageError("--out expects a directory, got ''");
    } else if (option == "--samples") {
      c.calibration_samples = static_cast<int>(parseInteger(option, value(), 1, 100000));
    } else if (option == "--validation") {
      c.validation_samples = static_cast<int>(parseInteger(option, value(), 0, 100000));
    } else if (option == "--seed") {
      c.seed = parseSeed(value());
    } else if (option == "--outliers") {
      c.outliers = static_cast<int>(parseInteger(option, value(), 0, 100000));
    } else if (option == "--robot-noise-mm") {
      c.robot_noise_mm = parseNumber(option, value(), 0);
    } else if (option == "--robot-noise-deg") {
      c.robot_noise_deg = parseNumber(option, value(), 0);
    } else if (option == "--image-noise") {
      c.render.noise_sigma = parseNumber(option, value(), 0);
    } else if (option == "--blur") {
      c.render.blur_sigma_px = parseNumber(option, value(), 0);
    } else if (option == "--width") {
      width = static_cast<int>(parseInteger(option, value(), 16, 20000));
    } else if (option == "--height") {
      height = static_cast<int>(parseInteger(option, value(), 16, 20000));
    } else if (option == "--light-on-dark") {
      if (inline_value) throw UsageError("--light-on-dark takes no value");
      c.render.light_on_dark = true;
    } else if (option == "--target") {
      c.target = pickcell::vision::loadTargetFile(value());
    } else if (option == "--k1") {
      const double k1 = parseNumber(option, value(), -1.0);
      if (k1 > 1.0) throw UsageError("--k1 expects a number in [-1, 1], got " + std::to_string(k1));
      c.true_camera.distortion[0] = k1;
    } else if (option == "--distance-mm") {
      c.working_distance_mm = parseNumber(option, value(), 1.0);
    } else if (option == "--mount") {
      c.mount = parseMount(value());
    } else if (option == "--threads") {
      args.threads = static_cast<int>(parseInteger(option, value(), 0, 256));
    } else {
      throw UsageError("unknown option '" + option + "' (see --help)");
    }
  }
  if (args.help) return args;
  if (args.out.empty()) throw UsageError("--out DIR is required");
  if (args.config.outliers > args.config.calibration_samples) {
    throw UsageError("--outliers expects at most --samples (" +
                     std::to_string(args.config.calibration_samples) + "), got " +
                     std::to_string(args.config.outliers));
  }
  if (width || height) {
    pickcell::sim::setImageSize(args.config, width.value_or(args.config.true_camera.width),
                                  height.value_or(args.config.true_camera.height));
  }
  return args;
}

}  // namespace

int main(int argc, char** argv) {
  Arguments args;
  try {
    args = parseArguments(argc, argv);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "pickcell-synth: %s\n", e.what());
    return 2;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "pickcell-synth: %s\n", e.what());
    return 2;
  } catch (const pickcell::InputError& e) {
    std::fprintf(stderr, "pickcell-synth: %s\n", e.what());
    return 2;
  }
  if (args.help) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  try {
    const auto start = std::chrono::steady_clock::now();
    const auto cell = pickcell::sim::generateCell(args.config);
    pickcell::sim::WriteOptions options;
    options.threads = args.threads;
    pickcell::sim::writeDataset(cell, args.out, options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("wrote %zu calibration and %zu validation samples (%zu outliers) to %s in %.1f s\n",
                cell.calibration.size(), cell.validation.size(), cell.outlier_indices.size(),
                args.out.c_str(), seconds);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "pickcell-synth: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pickcell-synth: %s\n", e.what());
    return 1;
  }
  return 0;
}
