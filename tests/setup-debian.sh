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
  systemd python3 >/dev/null
# An independent Modbus/TCP client for tests/drivers (pymodbus 3.0.0 in Debian 12).
apt-get install -y -qq --no-install-recommends python3-pymodbus python3-serial-asyncio >/dev/null
# A real browser for the status page's test (tests/service/test_status_page_browser.cpp).
apt-get install -y -qq --no-install-recommends chromium >/dev/null
