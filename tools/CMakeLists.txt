# Host command-line tools: build/<preset>/bin/rbd-<tool>, run as ./rbd <tool>.
find_package(CLI11 CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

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

foreach(tool rbd-rollout rbd-inspect rbd-predict rbd-score)
  target_compile_options(${tool} PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)
endforeach()
