#!/usr/bin/env bash
# Installs the system packages rbd needs, and only those that are missing.
#
#   scripts/install-deps.sh            install what is missing (Debian/Ubuntu)
#   scripts/install-deps.sh --list     print the package list and exit
#   scripts/install-deps.sh --check    exit 0 if everything is installed, 1 if not
#
# Idempotent and non-interactive. On a system without apt/dpkg it prints the
# package list (Debian names) and exits non-zero: install the equivalents by hand.
set -euo pipefail

# One line per package, with why we need it.
PACKAGES=(
  g++                 # host compiler (C++17)
  clang-14            # second compiler for the bit-exactness checks; libFuzzer (preset fuzz)
  clang-tidy-14       # static analysis of the runtime (scripts/static-analysis.sh)
  cppcheck            # static analysis of the runtime (scripts/static-analysis.sh)
  cmake               # build system (>= 3.20 for presets)
  ninja-build         # generator used by CMakePresets.json
  binutils            # nm, for the no-heap/no-exception symbol check
  libgtest-dev        # unit tests
  libeigen3-dev       # double-precision reference math (tests, data generation)
  libcli11-dev        # command lines of the host tools
  libflatbuffers-dev  # the model file format: header-only reader (runtime) and builder (exporter)
  flatbuffers-compiler # flatc: regenerating the schema header, decoding models to JSON
  libopencv-dev       # image down-sampling, PNG output, the evaluation's strips and plots
  nlohmann-json3-dev  # JSON: dataset meta.json, run configs, metrics, reports
  python3-numpy       # the test that opens datasets with numpy, as users do
  libtorch-dev        # LibTorch (C++ PyTorch): the trainer's networks, autograd, optimiser
  libgloo-dev         # Gloo headers for LibTorch's c10d process groups (multi-process training)
  libxnnpack-dev      # XNNPACK: the networks as XNNPACK operators, timed beside the runtime (rbd-bench)
  libpthreadpool-dev  # pthreadpool.h, which xnnpack.h includes
  googletest          # GoogleTest sources, built by each cross build with its compiler
  g++-aarch64-linux-gnu    # cross compiler: 64-bit Arm Linux (preset cross-aarch64)
  g++-arm-linux-gnueabihf  # cross compiler: 32-bit Arm Linux, hard float (cross-armhf)
  g++-riscv64-linux-gnu    # cross compiler: 64-bit RISC-V Linux (cross-riscv64)
  qemu-user           # runs the Linux cross builds' tests (qemu-aarch64, qemu-arm, qemu-riscv64)
  gcc-arm-none-eabi   # bare-metal Cortex-M compiler and binutils (cortex-m4f, cortex-m3)
  libnewlib-arm-none-eabi          # its C library (string functions, soft sqrtf)
  libstdc++-arm-none-eabi-newlib   # its C++ standard library headers (<cstdint>, <limits>, ...)
  qemu-system-arm     # runs the firmware images on the mps2-an386 / mps2-an385 boards
)

package_names() { printf '%s\n' "${PACKAGES[@]}"; }

is_installed() {
  [ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null || true)" = "installed" ]
}

case "${1:-}" in
  --list) package_names; exit 0 ;;
  --check|"") ;;
  -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "install-deps: unknown option '$1' (try --help)" >&2; exit 2 ;;
esac

if ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
  echo "install-deps: this is not a Debian/Ubuntu system (no apt-get/dpkg-query)." >&2
  echo "install-deps: install these packages (Debian names) or their equivalents, then rerun:" >&2
  package_names | sed 's/^/  /' >&2
  exit 1
fi

missing=()
for p in "${PACKAGES[@]}"; do
  is_installed "$p" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages are installed"
  exit 0
fi
if [ "${1:-}" = "--check" ]; then
  echo "install-deps: missing: ${missing[*]}"
  exit 1
fi

SUDO=()
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then
    SUDO=(sudo -n)
  else
    echo "install-deps: need root to install: ${missing[*]}" >&2
    echo "install-deps: run as root, or install sudo" >&2
    exit 1
  fi
fi

echo "install-deps: installing ${#missing[@]} missing package(s): ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${SUDO[@]}" apt-get update -qq
"${SUDO[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
