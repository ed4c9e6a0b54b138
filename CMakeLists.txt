cmake_minimum_required(VERSION 3.25)
project(pickcell VERSION 0.1.0 LANGUAGES CXX)

# C++20 for std::span and designated initialisers; g++ 12 on Debian 12 supports it fully.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# All programs land in build/bin, so the README commands name one place.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PICKCELL_BUILD_TESTS "Build the test suite" ON)
option(PICKCELL_BUILD_BENCHMARKS "Build the benchmark programs" ON)
option(PICKCELL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PICKCELL_TSAN "Build with ThreadSanitizer" OFF)
# clang only: instrument everything for libFuzzer and build the tests/fuzz harnesses (the plain
# corpus-replay programs of tests/fuzz are built in every configuration).
option(PICKCELL_FUZZ "Build the libFuzzer harnesses (clang; use with PICKCELL_SANITIZE)" OFF)

include(GNUInstallDirs)

# Every dependency is a Debian 12 package; nothing is downloaded at build time.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d aruco)
find_package(VISP 3.5 REQUIRED COMPONENTS visp_core visp_vision visp_detection)
find_package(Ceres 2.1 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# VISPConfig.cmake sets CMAKE_CXX_STANDARD to 17 itself; put ours back.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus>=3.1.6)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# The status web server and `pickcell status` (libcpp-httplib-dev). Debian builds cpp-httplib as a
# shared library with OpenSSL, zlib and brotli: its Cflags (-DCPPHTTPLIB_*_SUPPORT) must reach
# every file that includes httplib.h, or the classes differ from the library's.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib>=0.11)

# Warnings are errors in our own code; third-party headers come in as SYSTEM includes.
add_library(pickcell_warnings INTERFACE)
target_compile_options(pickcell_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
  -Woverloaded-virtual -Wnull-dereference -Wimplicit-fallthrough -Werror
  # g++ 12 reports false -Wrestrict positives inside libstdc++ string concatenation (GCC PR 105651).
  # clang (the fuzz preset) has no -Wrestrict.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

if(PICKCELL_SANITIZE AND PICKCELL_TSAN)
  message(FATAL_ERROR "PICKCELL_SANITIZE and PICKCELL_TSAN cannot be combined; use two build trees")
endif()
if(PICKCELL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
if(PICKCELL_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(PICKCELL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PICKCELL_FUZZ needs clang (libFuzzer); configure with the preset fuzz")
  endif()
  # Coverage feedback in every library; only the harnesses link libFuzzer (-fsanitize=fuzzer).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
# Debian's hardening flags (dpkg-buildflags: fortify, stackprotector; relro and bindnow are the
# programs' link options, src/app) for the optimised builds without a sanitizer: fortify needs -O1
# or more, and the sanitizers check what it checks (and intercept the same libc functions).
option(PICKCELL_HARDENING "Build with -D_FORTIFY_SOURCE=2 -fstack-protector-strong" ON)
if(PICKCELL_HARDENING AND NOT (PICKCELL_SANITIZE OR PICKCELL_TSAN OR PICKCELL_FUZZ))
  add_compile_options(-fstack-protector-strong
    "$<$<CONFIG:Release,RelWithDebInfo,MinSizeRel>:-U_FORTIFY_SOURCE;-D_FORTIFY_SOURCE=2>")
endif()

add_subdirectory(src)
add_subdirectory(drivers)

if(PICKCELL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

# The Debian package, `cpack -G DEB` in the build directory (after every install rule).
include(src/app/packaging/cpack.cmake)
