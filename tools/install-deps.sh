#!/usr/bin/env bash
# Installs every Debian 12 package magcal needs to build, test and run. Idempotent; run as root.
# Prints the packages it installs (and says when there is nothing to do).
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang-format ccache
  # numerics and reference field (lib/)
  libeigen3-dev libgeographiclib-dev geographiclib-tools liberfa-dev
  # configuration, command line, JSON, results
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libexpected-dev
  libfast-float-dev  # the telemetry CSV reader's number parse (lib/telemetry, header-only)
  # DDS, shared memory, security, hardware, systemd (daemon/, drivers/)
  cyclonedds-dev cyclonedds-tools libiceoryx-posh-dev libiceoryx-binding-c-dev iceoryx
  libgpiod-dev libsystemd-dev systemd openssl iproute2
  # Debian packages (tools/package.sh: debhelper, man pages with help2man, lintian) and the
  # deployment test (tests/deploy: a debootstrapped Debian 12 root booted with systemd-nspawn)
  debhelper help2man lintian debootstrap systemd-container
  # tests, benchmarks and plots
  googletest libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox
  # cross-vendor DDS interop test (tests/integration/interop): a Fast DDS subscriber generated
  # from idl/magcal.idl. fastddsgen is Java: this pulls a headless JRE (~40 packages, see
  # daemon/dds/README.md for the measured install time). The test skips when they are absent.
  libfastrtps-dev libfastcdr-dev fastddsgen
)

if [ "$(id -u)" -ne 0 ]; then
  SUDO=sudo
else
  SUDO=
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages are already installed"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} package(s): ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
