# Dataset generator: bodies, double-precision ground truth (Eigen),
# deterministic rasteriser (OpenCV for down-sampling and PNG).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

add_library(rbd_datagen STATIC portable_random.cpp mesh.cpp bodies.cpp simulate.cpp render.cpp generate.cpp)
add_library(rbd::datagen ALIAS rbd_datagen)
target_include_directories(rbd_datagen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(rbd_datagen PUBLIC Eigen3::Eigen rbd::host_common ${OpenCV_LIBS} nlohmann_json::nlohmann_json
                      Threads::Threads)
# Same float rules as the runtime so that a dataset is the same bytes with
# any compiler on one architecture.
target_compile_options(rbd_datagen PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)

add_executable(rbd-datagen datagen_main.cpp)
target_link_libraries(rbd-datagen PRIVATE rbd::datagen CLI11::CLI11)
target_compile_options(rbd-datagen PRIVATE -Wall -Wextra -Werror)
