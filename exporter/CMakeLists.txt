# Exporter: float networks -> .rbdm (BatchNorm folding, calibration in the
# flight runtime's own float kernels, int8 quantisation, FlatBuffer writer).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(rbd_exporter_core STATIC model_builder.cpp calibration.cpp range_search.cpp bias_correction.cpp
  model_reader.cpp attitude_noise.cpp)
add_library(rbd::exporter_core ALIAS rbd_exporter_core)
target_include_directories(rbd_exporter_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rbd_exporter_core PUBLIC rbd::runtime rbd::schema Eigen3::Eigen PRIVATE rbd::host_common)
target_compile_options(rbd_exporter_core PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)

# The checkpoint reader needs the LibTorch trainer.
if(RBD_WITH_TORCH AND TARGET rbd::trainer)
  find_package(CLI11 CONFIG REQUIRED)
  add_library(rbd_exporter_torch STATIC torch_networks.cpp quantisation_report.cpp model_import.cpp)
  add_library(rbd::exporter_torch ALIAS rbd_exporter_torch)
  target_include_directories(rbd_exporter_torch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(rbd_exporter_torch PUBLIC rbd::exporter_core rbd::trainer)
  target_compile_options(rbd_exporter_torch PRIVATE -Wall -Wextra)
  add_executable(rbd-export export_main.cpp)
  target_link_libraries(rbd-export PRIVATE rbd::exporter_torch CLI11::CLI11)
  target_compile_options(rbd-export PRIVATE -Wall -Wextra)
  add_executable(rbd-requantize requantize_main.cpp)
  target_link_libraries(rbd-requantize PRIVATE rbd::exporter_torch CLI11::CLI11)
  target_compile_options(rbd-requantize PRIVATE -Wall -Wextra)
  add_executable(rbd-import import_main.cpp)
  target_link_libraries(rbd-import PRIVATE rbd::exporter_torch rbd::host_common CLI11::CLI11)
  target_compile_options(rbd-import PRIVATE -Wall -Wextra)
endif()
