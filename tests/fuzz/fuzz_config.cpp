// libFuzzer target: the YAML readers pickcelld and pickcell read at start, each through its file
// entry point (the same YAML::LoadFile path the programs take): the daemon configuration
// (service::loadDaemonConfig, with its camera, modbus, jobs, commissioning and calibration keys),
// target.yaml (vision::loadTargetFile), camera.yaml (vision::loadCameraFile), a calibration file
// (calibration::readCalibrationFile) and a dataset's dataset.yaml (calibration::loadDataset).
//
// Input: the text of one YAML file, given to every reader. It is written to a scratch directory
// that also holds the shipped example files (config/*.yaml), so a configuration can name them by
// relative path. Beside the sanitizers it checks that bad input only ever ends in
// pickcell::InputError: any other exception (yaml-cpp's own, std::invalid_argument ...) escaping
// a reader is a finding, because the programs then cannot name the file, line and key.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <typeinfo>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "io/errors.hpp"
#include "service/daemon_config.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace {

namespace fs = std::filesystem;

// The scratch directory: <dir>/pickcelld.yaml is the input; the examples beside it; <dir>/dataset
// a dataset whose dataset.yaml is a link to the input.
class Scratch {
 public:
  Scratch() {
    std::string pattern = (fs::temp_directory_path() / "pickcell-fuzz-config-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    dir_ = pattern;
    const fs::path examples = fs::path(PICKCELL_SOURCE_DIR) / "config";
    for (const char* name :
         {"sim-calibration.yaml", "work-target.yaml", "flange-board.yaml", "charuco-board.yaml"}) {
      fs::copy_file(examples / name, dir_ / name);
    }
    fs::create_directory(dir_ / "dataset");
    fs::copy_file(examples / "work-target.yaml", dir_ / "dataset" / "target.yaml");
    std::ofstream(dir_ / "dataset" / "poses.csv") << "image,x,y,z,roll,pitch,yaw\n"
                                                     "a.png,400,0,500,180,0,0\n"
                                                     "b.png,450,20,480,175,5,30\n";
    fs::create_symlink("../pickcelld.yaml", dir_ / "dataset" / "dataset.yaml");
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;

  fs::path write(const std::uint8_t* data, std::size_t size) const {
    const fs::path file = dir_ / "pickcelld.yaml";
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    return file;
  }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
};

template <typename F>
void expectOnlyInputErrors(const char* reader, F&& read) {
  try {
    read();
  } catch (const pickcell::InputError&) {
    // The documented outcome for bad input.
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_config: %s: '%s' escaped as %s, not pickcell::InputError\n", reader,
                 e.what(), typeid(e).name());
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const Scratch scratch;
  const fs::path file = scratch.write(data, size);
  expectOnlyInputErrors("loadDaemonConfig", [&] { pickcell::service::loadDaemonConfig(file); });
  expectOnlyInputErrors("loadTargetFile", [&] { pickcell::vision::loadTargetFile(file.string()); });
  expectOnlyInputErrors("loadCameraFile", [&] { pickcell::vision::loadCameraFile(file); });
  expectOnlyInputErrors("readCalibrationFile",
                        [&] { pickcell::calibration::readCalibrationFile(file); });
  expectOnlyInputErrors("loadDataset",
                        [&] { pickcell::calibration::loadDataset(scratch.dir() / "dataset"); });
  return 0;
}
