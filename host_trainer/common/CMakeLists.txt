# Host-side helpers shared by the data generator, trainer and exporter:
# .npy I/O (memory-mapped reading), crash-safe outputs, progress bars,
# allocator settings for the LibTorch tools, and the alignment of learned
# attitudes and inertia with the truth (Eigen, double precision).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(rbd_host_common STATIC npy.cpp atomic_output.cpp progress.cpp memory.cpp alignment.cpp)
add_library(rbd::host_common ALIAS rbd_host_common)
target_include_directories(rbd_host_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rbd_host_common PUBLIC Eigen3::Eigen)
target_compile_options(rbd_host_common PRIVATE -Wall -Wextra -Werror)
