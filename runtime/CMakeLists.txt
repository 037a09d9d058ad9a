# The flight runtime: C++17, no heap, no exceptions, no RTTI, deterministic.
# Depends on the C++ standard library headers and FlatBuffers' header-only
# reader. The FlatBuffers headers are copied into the build tree so that a
# (cross) build sees that folder alone, never the host's whole /usr/include.
find_path(RBD_FLATBUFFERS_INCLUDE_DIR flatbuffers/flatbuffers.h
  HINTS ${FLATBUFFERS_INCLUDE_DIR} /usr/include /usr/local/include NO_CMAKE_FIND_ROOT_PATH)
if(NOT RBD_FLATBUFFERS_INCLUDE_DIR)
  message(FATAL_ERROR "FlatBuffers headers not found (Debian: libflatbuffers-dev; or -DFLATBUFFERS_INCLUDE_DIR=...)")
endif()
set(RBD_FLATBUFFERS_COPY ${CMAKE_BINARY_DIR}/flatbuffers_include)
file(COPY ${RBD_FLATBUFFERS_INCLUDE_DIR}/flatbuffers DESTINATION ${RBD_FLATBUFFERS_COPY})

add_library(rbd_runtime STATIC
  src/status.cpp
  src/detmath.cpp
  src/linalg.cpp
  src/so3.cpp
  src/dynamics.cpp
  src/state_fit.cpp
  src/attitude_filter.cpp
  src/attitude_tracker.cpp
  src/model.cpp
  src/network.cpp
  src/predictor.cpp
  src/c_api.cpp
  src/kernels/reference_f32.cpp
  src/kernels/reference_i8.cpp
  src/kernels/fast_i8.cpp
  src/kernels/fast_f32.cpp
  src/kernels/x86_avx512.cpp
  src/kernels/x86_cpu.cpp
  src/kernels/x86_avx2.cpp
  src/kernels/x86_f32.cpp
  src/kernels/arm_neon.cpp
  src/kernels/arm_dsp.cpp
)
add_library(rbd::runtime ALIAS rbd_runtime)
include(GNUInstallDirs)
target_include_directories(rbd_runtime PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(rbd_runtime SYSTEM PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/schema ${RBD_FLATBUFFERS_COPY})
target_compile_features(rbd_runtime PUBLIC cxx_std_17)
target_compile_options(rbd_runtime PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS})
# Code that calls the runtime computes with its inline float functions
# (rbd/linalg.h): it gets the determinism flags too (cmake/RbdFlightFlags.cmake).
target_compile_options(rbd_runtime INTERFACE ${RBD_DETERMINISM_OPTIONS})
set_target_properties(rbd_runtime PROPERTIES EXPORT_NAME runtime)

# Host tools (exporter, inspect) read and write the same schema.
add_library(rbd_schema INTERFACE)
add_library(rbd::schema ALIAS rbd_schema)
target_include_directories(rbd_schema SYSTEM INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/schema ${RBD_FLATBUFFERS_COPY})

# The installed package: headers, library, schema, CMake package, rbd.pc
# (docs/porting.md); the bare-metal and cross builds install the same.
include(RbdInstall)
