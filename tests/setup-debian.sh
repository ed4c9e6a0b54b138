#!/bin/sh
# Installs every Debian 12 package pickcell needs to build and test. Run as root.
set -eu
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends \
  ca-certificates g++ cmake make pkg-config \
  libvisp-dev libopencv-dev libopencv-contrib-dev libceres-dev libeigen3-dev libyaml-cpp-dev \
  nlohmann-json3-dev zlib1g-dev libmodbus-dev libsystemd-dev libgtest-dev libgmock-dev libbenchmark-dev \
  libaravis-dev libusb-1.0-0-dev aravis-tools-cli libcpp-httplib-dev help2man \
  systemd python3 ccache >/dev/null
# The Debian package and its check (tests/package/check-package.sh): dpkg-shlibdeps and file for
# cpack's dependencies and stripping, lintian, man-db (systemd-analyze verify --man, man -l),
# bash-completion for the completion check.
apt-get install -y -qq --no-install-recommends \
  lintian dpkg-dev file man-db bash-completion >/dev/null
# The fuzz preset (tests/fuzz/ci-fuzz.sh): clang with its sanitizer and libFuzzer runtimes
# (libclang-rt-14-dev is only recommended by clang, so named here).
apt-get install -y -qq --no-install-recommends clang libclang-rt-14-dev libfuzzer-14-dev >/dev/null
# An independent Modbus/TCP client for tests/drivers (pymodbus 3.0.0 in Debian 12).
apt-get install -y -qq --no-install-recommends python3-pymodbus python3-serial-asyncio >/dev/null
# A real browser for the status page's test (tests/service/test_status_page_browser.cpp).
apt-get install -y -qq --no-install-recommends chromium >/dev/null
