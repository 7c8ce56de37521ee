#!/usr/bin/env bash
# Installs every Debian package that the build, the tests and the stages need.
# Idempotent; run as root (or with sudo) on Debian 12.
set -euo pipefail

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git
  # SfM
  colmap
  # libraries
  libeigen3-dev libopencv-dev libceres-dev libflann-dev liblz4-dev libsqlite3-dev sqlite3
  libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  # carf_serve's HTTP server
  libcpp-httplib-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # text encoder: model fetch (pip download) and the PyTorch reference in the tests
  python3 python3-pip python3-numpy python3-torch
  # the report test renders eval/report.html headless; carf_serve's page is tested in it through Selenium
  chromium chromium-driver python3-selenium
  # the Slurm executor's test starts a one-node cluster (scripts/slurm_local.sh)
  slurm-wlm munge
)

export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${PACKAGES[@]}" > /dev/null

# Extra setup steps of individual libraries (each idempotent).
for step in "$(dirname "$0")"/setup.d/*.sh; do
  [ -e "$step" ] || continue
  echo "setup: $(basename "$step")"
  bash "$step"
done
echo "setup: done"
