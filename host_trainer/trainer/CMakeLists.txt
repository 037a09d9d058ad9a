# The LibTorch trainer: models, losses, training loop, evaluation.
# LibTorch code lives in five translation units (so3_torch, models, hgn,
# train, eval); the public headers train.h / eval.h / dataset.h are
# torch-free, so the command-line front ends and most tests compile fast.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CLI11 CONFIG REQUIRED)

add_library(rbd_trainer STATIC
  dataset.cpp
  figures.cpp
  so3_torch.cpp
  models.cpp
  hgn.cpp
  train.cpp
  distributed.cpp
  eval.cpp
  learning_curve.cpp
  schedule.cpp
  chart.cpp
  model_inertia.cpp
  baseline.cpp
)
add_library(rbd::trainer ALIAS rbd_trainer)
target_include_directories(rbd_trainer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rbd_trainer
  PUBLIC rbd::host_common nlohmann_json::nlohmann_json Eigen3::Eigen ${TORCH_LIBRARIES}
  PRIVATE ${OpenCV_LIBS} rbd::runtime)
target_include_directories(rbd_trainer SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# model_inertia.cpp reads a model file as the host tools do (tools/model_file.h).
target_include_directories(rbd_trainer PRIVATE ${PROJECT_SOURCE_DIR}/tools)
target_compile_options(rbd_trainer PRIVATE -Wall -Wextra)

add_executable(rbd-train train_main.cpp)
target_link_libraries(rbd-train PRIVATE rbd::trainer CLI11::CLI11)
target_compile_options(rbd-train PRIVATE -Wall -Wextra -Werror)

add_executable(rbd-plot plot_main.cpp)
target_link_libraries(rbd-plot PRIVATE rbd::trainer CLI11::CLI11)
target_compile_options(rbd-plot PRIVATE -Wall -Wextra -Werror)

add_executable(rbd-eval eval_main.cpp)
target_link_libraries(rbd-eval PRIVATE rbd::trainer CLI11::CLI11)
target_compile_options(rbd-eval PRIVATE -Wall -Wextra -Werror)

add_executable(rbd-chart chart_main.cpp)
target_link_libraries(rbd-chart PRIVATE rbd::trainer CLI11::CLI11)
target_compile_options(rbd-chart PRIVATE -Wall -Wextra -Werror)

add_executable(rbd-baseline baseline_main.cpp)
target_link_libraries(rbd-baseline PRIVATE rbd::trainer CLI11::CLI11)
target_compile_options(rbd-baseline PRIVATE -Wall -Wextra -Werror)
