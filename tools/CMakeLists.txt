# Host command-line tools: build/<preset>/bin/rbd-<tool>, run as ./rbd <tool>.
find_package(CLI11 CONFIG REQUIRED)

add_executable(rbd-rollout rollout_main.cpp)
target_link_libraries(rbd-rollout PRIVATE rbd::runtime CLI11::CLI11)
target_compile_options(rbd-rollout PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra)
