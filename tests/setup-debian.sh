#!/bin/sh
# Installs every Debian 12 package pickcell needs to build and test. Run as root.
set -eu
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends \
  ca-certificates g++ cmake make pkg-config \
  libvisp-dev libopencv-dev libceres-dev libeigen3-dev libyaml-cpp-dev \
  libmodbus-dev libsystemd-dev libgtest-dev libgmock-dev libbenchmark-dev \
  python3 >/dev/null
