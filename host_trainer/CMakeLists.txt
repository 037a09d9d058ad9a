# Host side: shared helpers and the dataset generator (Eigen, OpenCV); the
# LibTorch trainer joins when RBD_WITH_TORCH is ON.
add_subdirectory(common)
find_package(CLI11 CONFIG REQUIRED)
add_subdirectory(datagen)
if(RBD_WITH_TORCH)
  add_subdirectory(trainer)
endif()
