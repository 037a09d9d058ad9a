# Host-side helpers shared by the data generator, trainer and exporter:
# .npy I/O (memory-mapped reading), crash-safe outputs, progress bars,
# allocator settings for the LibTorch tools.
add_library(rbd_host_common STATIC npy.cpp atomic_output.cpp progress.cpp memory.cpp)
add_library(rbd::host_common ALIAS rbd_host_common)
target_include_directories(rbd_host_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(rbd_host_common PRIVATE -Wall -Wextra -Werror)
