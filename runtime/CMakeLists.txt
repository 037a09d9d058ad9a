# The flight runtime: C++17, no heap, no exceptions, no RTTI, deterministic.
add_library(rbd_runtime STATIC
  src/status.cpp
  src/detmath.cpp
  src/linalg.cpp
  src/so3.cpp
  src/dynamics.cpp
)
add_library(rbd::runtime ALIAS rbd_runtime)
target_include_directories(rbd_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(rbd_runtime PUBLIC cxx_std_17)
target_compile_options(rbd_runtime PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS})
