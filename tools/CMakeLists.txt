# Host command-line tools: build/<preset>/bin/rbd-<tool>, run as ./rbd <tool>.
find_package(CLI11 CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(Threads REQUIRED)

add_executable(rbd-rollout rollout_main.cpp)
target_link_libraries(rbd-rollout PRIVATE rbd::runtime CLI11::CLI11)

add_executable(rbd-inspect inspect_main.cpp)
target_link_libraries(rbd-inspect PRIVATE rbd::runtime rbd::schema CLI11::CLI11 Eigen3::Eigen nlohmann_json::nlohmann_json)

add_executable(rbd-predict predict_main.cpp)
target_include_directories(rbd-predict PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(rbd-predict PRIVATE rbd::runtime rbd::host_common CLI11::CLI11 nlohmann_json::nlohmann_json
                      ${OpenCV_LIBS})

add_executable(rbd-score score_main.cpp)
target_include_directories(rbd-score PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(rbd-score PRIVATE rbd::runtime rbd::host_common CLI11::CLI11 nlohmann_json::nlohmann_json
                      ${OpenCV_LIBS})

add_library(rbd_relabel STATIC relabel.cpp)
add_library(rbd::relabel ALIAS rbd_relabel)
target_include_directories(rbd_relabel PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rbd_relabel PUBLIC rbd::runtime)
target_compile_options(rbd_relabel PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)
add_executable(rbd-relabel relabel_main.cpp)
target_link_libraries(rbd-relabel PRIVATE rbd::relabel rbd::host_common CLI11::CLI11 Eigen3::Eigen
                      nlohmann_json::nlohmann_json Threads::Threads)

foreach(tool rbd-rollout rbd-inspect rbd-predict rbd-score rbd-relabel)
  target_compile_options(${tool} PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)
endforeach()
