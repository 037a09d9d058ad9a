cmake_minimum_required(VERSION 3.20)
project(rbd VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------------------
# Options. The flight runtime needs nothing but a C++17 compiler; every other
# part can be switched off so that `-DRBD_BUILD_HOST_TOOLS=OFF
# -DRBD_BUILD_TESTS=OFF -DRBD_WITH_TORCH=OFF` builds the runtime alone. Taken
# into another project (add_subdirectory, FetchContent: docs/porting.md), the
# runtime alone is the default.
# ---------------------------------------------------------------------------
set(RBD_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(RBD_TOP_LEVEL ON)
endif()
option(RBD_BUILD_TESTS "Build the unit tests (GoogleTest, Eigen reference)" ${RBD_TOP_LEVEL})
option(RBD_BUILD_HOST_TOOLS "Build the host command-line tools (CLI11)" ${RBD_TOP_LEVEL})
option(RBD_WITH_TORCH "Build the LibTorch parts (trainer, exporter, benchmarks)" OFF)
option(RBD_FUZZ "Build the libFuzzer harnesses of the runtime (clang; tests/fuzz/README.md)" OFF)
option(RBD_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer (docs/safety.md)" OFF)

# Bare metal (toolchains/arm-none-eabi-*.cmake) has no operating system: it
# builds the runtime, the firmware examples and their checks, nothing else.
set(RBD_BARE_METAL OFF)
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  set(RBD_BARE_METAL ON)
endif()
set(rbd_firmware_default OFF)
if(RBD_BARE_METAL AND RBD_TOP_LEVEL)
  set(rbd_firmware_default ON)
endif()
option(RBD_BUILD_FIRMWARE "Build the bare-metal firmware examples (bare-metal toolchains only)" ${rbd_firmware_default})
option(RBD_BUILD_EXAMPLES "Build the embedded-Linux flight loop (firmware_examples/linux_flight)" ${RBD_TOP_LEVEL})
if(CMAKE_CROSSCOMPILING AND (RBD_BUILD_HOST_TOOLS OR RBD_WITH_TORCH))
  message(FATAL_ERROR "rbd: a cross build holds the runtime and its tests only: "
                      "set RBD_BUILD_HOST_TOOLS=OFF and RBD_WITH_TORCH=OFF (the cross presets do)")
endif()
if(RBD_FUZZ AND (RBD_BUILD_TESTS OR CMAKE_CROSSCOMPILING))
  # The fuzz build instruments the runtime library with sanitizers; the unit
  # tests' symbol checks and golden runs need the uninstrumented one.
  message(FATAL_ERROR "rbd: RBD_FUZZ=ON is a host build of its own: set RBD_BUILD_TESTS=OFF (cmake --preset fuzz does)")
endif()
if(RBD_BUILD_FIRMWARE AND NOT RBD_BARE_METAL)
  message(FATAL_ERROR "rbd: RBD_BUILD_FIRMWARE needs a bare-metal toolchain (toolchains/arm-none-eabi-*.cmake)")
endif()

if(RBD_SANITIZE)
  if(CMAKE_CROSSCOMPILING OR RBD_FUZZ)
    message(FATAL_ERROR "rbd: RBD_SANITIZE is a host build (cmake --preset sanitize)")
  endif()
  # Every target, the runtime included; a sanitizer report aborts the test.
  # vptr is off: the runtime has no RTTI by design.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Every executable lands in build/<preset>/bin so that `./rbd <tool>` finds it.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(RbdFlightFlags)

add_subdirectory(runtime)

if(RBD_WITH_TORCH)
  if(NOT RBD_BUILD_HOST_TOOLS)
    message(FATAL_ERROR "RBD_WITH_TORCH=ON needs RBD_BUILD_HOST_TOOLS=ON (the trainer is a host tool)")
  endif()
  find_package(Torch REQUIRED)
  message(STATUS "rbd: LibTorch ${Torch_VERSION} found")
endif()

if(RBD_BUILD_HOST_TOOLS)
  add_subdirectory(host_trainer)
  add_subdirectory(exporter)
  add_subdirectory(tools)
endif()

if(RBD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Runtime vs LibTorch benchmarks (bench/), when Google Benchmark is installed.
if(RBD_WITH_TORCH AND NOT RBD_SANITIZE)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "rbd: Google Benchmark not found (Debian: libbenchmark-dev): no rbd-bench")
  endif()
endif()

if(RBD_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()

if(RBD_BUILD_FIRMWARE)
  add_subdirectory(firmware_examples/cortex_m_qemu)
elseif(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND RBD_BUILD_EXAMPLES)
  # The embedded-Linux loop: host builds and the Linux cross targets.
  add_subdirectory(firmware_examples/linux_flight)
endif()

# `cpack` in a build directory: a .deb of the runtime component alone, for
# the build's architecture (docs/porting.md). Not for bare metal.
if(RBD_TOP_LEVEL AND NOT RBD_BARE_METAL)
  include(RbdPackage)
endif()
