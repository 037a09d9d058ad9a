# A flight project that takes the rbd runtime into its own build: this file
# lives outside rbd's build and finds the runtime in one of three ways
# (docs/porting.md):
#   cmake -S examples/consumer -B b -DCMAKE_PREFIX_PATH=<prefix>       installed package (default)
#   cmake -S examples/consumer -B b -DRBD_CONSUME=subdirectory -DRBD_SOURCE_DIR=<rbd checkout>
#   cmake -S examples/consumer -B b -DRBD_CONSUME=fetchcontent -DRBD_GIT_REPOSITORY=<url> [-DRBD_GIT_TAG=<tag>]
# Cross builds add their own -DCMAKE_TOOLCHAIN_FILE=...
cmake_minimum_required(VERSION 3.20)
project(rbd_consumer LANGUAGES CXX)

set(RBD_CONSUME package CACHE STRING "how to find the rbd runtime: package, subdirectory or fetchcontent")
set_property(CACHE RBD_CONSUME PROPERTY STRINGS package subdirectory fetchcontent)

if(RBD_CONSUME STREQUAL "package")
  find_package(rbd 0.1 REQUIRED CONFIG)
elseif(RBD_CONSUME STREQUAL "subdirectory")
  if(NOT EXISTS "${RBD_SOURCE_DIR}/CMakeLists.txt")
    message(FATAL_ERROR "RBD_CONSUME=subdirectory needs -DRBD_SOURCE_DIR=<rbd checkout>")
  endif()
  add_subdirectory(${RBD_SOURCE_DIR} rbd EXCLUDE_FROM_ALL)
elseif(RBD_CONSUME STREQUAL "fetchcontent")
  if(NOT RBD_GIT_REPOSITORY)
    message(FATAL_ERROR "RBD_CONSUME=fetchcontent needs -DRBD_GIT_REPOSITORY=<url or path>")
  endif()
  set(RBD_GIT_TAG main CACHE STRING "the rbd revision to fetch")
  include(FetchContent)
  FetchContent_Declare(rbd GIT_REPOSITORY ${RBD_GIT_REPOSITORY} GIT_TAG ${RBD_GIT_TAG})
  FetchContent_MakeAvailable(rbd)
else()
  message(FATAL_ERROR "RBD_CONSUME must be package, subdirectory or fetchcontent, not '${RBD_CONSUME}'")
endif()

add_executable(rbd-consumer main.cpp)
# rbd::runtime brings its headers and the flags its float code needs.
target_link_libraries(rbd-consumer PRIVATE rbd::runtime)
