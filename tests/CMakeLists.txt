# (Not in the sanitizer build: there the runtime is instrumented on purpose.)
if(NOT RBD_SANITIZE)
  # The flight library must reference no heap, exception or libm transcendental
  # symbol, on every target. The check runs on the real archive (with the
  # target's nm), and on a deliberately bad archive that it must reject (so a
  # broken check cannot pass silently).
  add_test(NAME runtime_symbols_no_heap_no_exceptions_no_libm
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:rbd_runtime>
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_runtime_symbols.cmake)
  add_library(rbd_symbol_check_bad STATIC EXCLUDE_FROM_ALL symbol_check/bad_symbols.cpp)
  add_test(NAME runtime_symbols_check_rejects_bad_library_build
    COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target rbd_symbol_check_bad)
  set_tests_properties(runtime_symbols_check_rejects_bad_library_build PROPERTIES FIXTURES_SETUP bad_symbol_lib)
  add_test(NAME runtime_symbols_check_rejects_bad_library
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:rbd_symbol_check_bad>
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_runtime_symbols.cmake)
  set_tests_properties(runtime_symbols_check_rejects_bad_library PROPERTIES
    WILL_FAIL TRUE FIXTURES_REQUIRED bad_symbol_lib)
  # The image mode (allow-list, used on firmware images) must reject it too.
  add_test(NAME runtime_symbols_image_check_rejects_bad_objects
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:rbd_symbol_check_bad>
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_runtime_symbols.cmake)
  set_tests_properties(runtime_symbols_image_check_rejects_bad_objects PROPERTIES
    WILL_FAIL TRUE FIXTURES_REQUIRED bad_symbol_lib)
  # The bad archive is deleted after use, so no build tree keeps a library that
  # breaks the flight rules lying next to the real one.
  add_test(NAME runtime_symbols_check_bad_library_cleanup
    COMMAND ${CMAKE_COMMAND} -E rm -f $<TARGET_FILE:rbd_symbol_check_bad>)
  set_tests_properties(runtime_symbols_check_bad_library_cleanup PROPERTIES FIXTURES_CLEANUP bad_symbol_lib)
  set_tests_properties(runtime_symbols_no_heap_no_exceptions_no_libm
    runtime_symbols_check_rejects_bad_library_build runtime_symbols_check_rejects_bad_library
    runtime_symbols_image_check_rejects_bad_objects runtime_symbols_check_bad_library_cleanup
    PROPERTIES LABELS unit)
endif()

# Static analysis of runtime/ (clang-tidy-14 + cppcheck, label "static"), in
# host builds with host tools only: the runtime-* and cross builds of the
# bit-exactness matrix compile the same sources and would only repeat it.
# Its compile database lives in this build tree, so parallel builds never share one.
if(RBD_BUILD_HOST_TOOLS AND NOT CMAKE_CROSSCOMPILING AND NOT RBD_SANITIZE)
  find_program(RBD_CLANG_TIDY_14 clang-tidy-14)
  find_program(RBD_CPPCHECK cppcheck)
  find_program(RBD_CLANGXX_14 clang++-14)
  if(RBD_CLANG_TIDY_14 AND RBD_CPPCHECK AND RBD_CLANGXX_14)
    add_test(NAME runtime_static_analysis
      COMMAND ${CMAKE_SOURCE_DIR}/scripts/static-analysis.sh -j 2 --build-dir ${CMAKE_BINARY_DIR}/static-analysis)
    set_tests_properties(runtime_static_analysis PROPERTIES
      LABELS static PROCESSORS 2 TIMEOUT 300
      ENVIRONMENT "CLANG_TIDY=${RBD_CLANG_TIDY_14};CPPCHECK=${RBD_CPPCHECK};CLANGXX=${RBD_CLANGXX_14}")
  else()
    message(STATUS "rbd: clang-tidy-14, cppcheck or clang++-14 not found: no runtime_static_analysis test")
  endif()
  # The ./rbd script's reproduce arguments and relabel rounds' names; it checks
  # them before it installs or builds anything, so the test needs neither.
  add_test(NAME rbd_reproduce_arguments
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/reproduce_arguments.sh ${PROJECT_SOURCE_DIR}/rbd)
  set_tests_properties(rbd_reproduce_arguments PROPERTIES LABELS unit TIMEOUT 60)
endif()

# Bare metal has no GoogleTest: there the firmware image runs the golden
# checks (firmware_examples/cortex_m_qemu).
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  return()
endif()

# Golden vectors of the committed test models (tests/golden): every build of
# the matrix and every Linux cross target reproduces the committed dumps of
# `rbd-predict --dump` bit for bit (under the cross emulator when there is one).
add_executable(golden_predict golden/golden_predict.cpp)
target_include_directories(golden_predict PRIVATE ${CMAKE_SOURCE_DIR}/tools)
target_link_libraries(golden_predict PRIVATE rbd::runtime)
set_target_properties(golden_predict PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
string(JOIN " " rbd_emulator ${CMAKE_CROSSCOMPILING_EMULATOR})
foreach(kind f32 int8)
  add_test(NAME golden_model_${kind}_prediction
    COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_emulator}" -DPROGRAM=$<TARGET_FILE:golden_predict>
            -DMODEL=${CMAKE_CURRENT_SOURCE_DIR}/golden/models/test.${kind}.rbdm
            -DFRAME0=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/frame0.rgb
            -DFRAME1=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/frame1.rgb -DSTATES=100
            -DEXPECTED=${CMAKE_CURRENT_SOURCE_DIR}/golden/expected/test.${kind}.dump
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/golden_${kind}.dump
            -P ${CMAKE_CURRENT_SOURCE_DIR}/golden/compare_dump.cmake)
  set_tests_properties(golden_model_${kind}_prediction PROPERTIES LABELS unit)
  # The shipped prism model on a frame pair of the held-out demo set.
  add_test(NAME golden_shipped_prism_${kind}_prediction
    COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_emulator}" -DPROGRAM=$<TARGET_FILE:golden_predict>
            -DMODEL=${CMAKE_SOURCE_DIR}/models/prism.${kind}.rbdm
            -DFRAME0=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/prism_frame0.rgb
            -DFRAME1=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/prism_frame1.rgb -DSTATES=100
            -DEXPECTED=${CMAKE_CURRENT_SOURCE_DIR}/golden/expected/prism.${kind}.dump
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/golden_prism_${kind}.dump
            -P ${CMAKE_CURRENT_SOURCE_DIR}/golden/compare_dump.cmake)
  set_tests_properties(golden_shipped_prism_${kind}_prediction PROPERTIES LABELS unit)
endforeach()
# The hash the Cortex-M firmware checks (tests/golden/expected/test.int8.30.fnv).
add_test(NAME golden_model_int8_firmware_hash
  COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_emulator}" -DPROGRAM=$<TARGET_FILE:golden_predict>
          -DMODEL=${CMAKE_CURRENT_SOURCE_DIR}/golden/models/test.int8.rbdm
          -DFRAME0=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/frame0.rgb
          -DFRAME1=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/frame1.rgb "-DSTATES=30;--fnv"
          -DEXPECTED=${CMAKE_CURRENT_SOURCE_DIR}/golden/expected/test.int8.30.fnv
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/golden_int8_30.fnv
          -P ${CMAKE_CURRENT_SOURCE_DIR}/golden/compare_dump.cmake)
set_tests_properties(golden_model_int8_firmware_hash PROPERTIES LABELS unit)

if(CMAKE_CROSSCOMPILING)
  include(RbdCrossTestDeps)
  # Proves that the cross build sees none of the host's system headers.
  add_library(rbd_cross_header_check OBJECT cross/host_headers_hidden.cpp)
else()
  find_package(GTest REQUIRED)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
endif()
include(GoogleTest)

# Unit tests of the flight runtime against an independent double-precision
# reference (Eigen). Label "unit"; long or benchmark tests get "long"/"bench"
# and are left out of the default run (CMakePresets.json test presets).
# Test executables live apart from the tools in bin/, so ./rbd <tool> finds tools only.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

function(rbd_unit_test name)
  add_executable(${name} unit/${name}.cpp ${ARGN})
  target_link_libraries(${name} PRIVATE rbd::runtime GTest::gtest_main Eigen3::Eigen)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra)
  gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endfunction()

rbd_unit_test(detmath_test)
rbd_unit_test(linalg_so3_test)
rbd_unit_test(log_map_test)
rbd_unit_test(dynamics_test)
rbd_unit_test(state_fit_test)
rbd_unit_test(attitude_filter_test)
rbd_unit_test(determinism_test)
# The fast kernels against the reference ones (internal headers of the runtime).
rbd_unit_test(kernels_test)
target_include_directories(kernels_test PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src)
target_link_libraries(kernels_test PRIVATE rbd::schema)
rbd_unit_test(kernels_x86_test)
target_include_directories(kernels_x86_test PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src)
target_link_libraries(kernels_x86_test PRIVATE rbd::schema)
rbd_unit_test(kernels_neon_test)
target_include_directories(kernels_neon_test PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src)
target_link_libraries(kernels_neon_test PRIVATE rbd::schema)
# The driver behind docs/arm-kernels.md's instruction counts (not a test):
# built for aarch64 so that it keeps compiling; the doc has its command.
if(CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64")
  add_executable(arm_kernel_counts ${PROJECT_SOURCE_DIR}/bench/arm_kernel_counts.cpp)
  target_include_directories(arm_kernel_counts PRIVATE ${PROJECT_SOURCE_DIR}/runtime/src)
  target_link_libraries(arm_kernel_counts PRIVATE rbd::runtime rbd::schema)
  target_compile_options(arm_kernel_counts PRIVATE ${RBD_HOST_FLOAT_OPTIONS})
endif()

# Host-side code (exceptions allowed; not flight code).
if(RBD_BUILD_HOST_TOOLS)
  function(rbd_host_test name)
    rbd_unit_test(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE rbd::host_common)
  endfunction()
  rbd_host_test(host_io_test)
  rbd_host_test(datagen_test)
  target_link_libraries(datagen_test PRIVATE rbd::datagen)
  rbd_host_test(model_test)
  target_link_libraries(model_test PRIVATE rbd::exporter_core)
  rbd_host_test(calibration_test)
  target_link_libraries(calibration_test PRIVATE rbd::exporter_core)
  rbd_host_test(attitude_noise_test)
  target_link_libraries(attitude_noise_test PRIVATE rbd::exporter_core)
  rbd_host_test(relabel_test)
  target_link_libraries(relabel_test PRIVATE rbd::relabel)

  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  add_executable(make_test_models model/make_test_models.cpp)
  target_include_directories(make_test_models PRIVATE unit ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(make_test_models PRIVATE rbd::exporter_core ${OpenCV_LIBS})
  target_compile_options(make_test_models PRIVATE ${RBD_HOST_FLOAT_OPTIONS})
  add_test(NAME model_tools_cli
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/model/cli_test.sh ${CMAKE_BINARY_DIR}/bin ${CMAKE_BINARY_DIR}/tests
            ${CMAKE_SOURCE_DIR}/runtime/schema/rbd_model.fbs)
  # The committed generated header is what flatc makes from the schema.
  add_test(NAME schema_generated_header_is_current
    COMMAND ${CMAKE_COMMAND} -DSCHEMA=${CMAKE_SOURCE_DIR}/runtime/schema/rbd_model.fbs
            -DCOMMITTED=${CMAKE_SOURCE_DIR}/runtime/schema/rbd_model_generated.h -DOUT=${CMAKE_BINARY_DIR}/schema_check
            -P ${CMAKE_CURRENT_SOURCE_DIR}/model/check_generated_header.cmake)
  add_test(NAME shipped_models_verify
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/model/shipped_models_test.sh ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR}/models)
  set_tests_properties(model_tools_cli schema_generated_header_is_current shipped_models_verify PROPERTIES LABELS unit)
  add_test(NAME datagen_cli
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/datagen/cli_test.sh $<TARGET_FILE:rbd-datagen>
            ${CMAKE_CURRENT_SOURCE_DIR}/datagen/check_with_numpy.py)
  set_tests_properties(datagen_cli PROPERTIES LABELS unit)
endif()

# The LibTorch trainer (label "unit"; the tests pin LibTorch to one thread).
if(RBD_WITH_TORCH)
  function(rbd_trainer_test name)
    rbd_host_test(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE rbd::trainer)
  endfunction()
  rbd_trainer_test(trainer_so3_test)
  rbd_trainer_test(trainer_data_test)
  rbd_trainer_test(trainer_training_test)
  target_compile_definitions(trainer_training_test PRIVATE RBD_TRAIN_EXE="$<TARGET_FILE:rbd-train>")
  add_dependencies(trainer_training_test rbd-train)
  rbd_trainer_test(trainer_distributed_test)
  target_compile_definitions(trainer_distributed_test PRIVATE RBD_TRAIN_EXE="$<TARGET_FILE:rbd-train>")
  add_dependencies(trainer_distributed_test rbd-train)
  rbd_trainer_test(trainer_learning_test)
  target_compile_definitions(trainer_learning_test PRIVATE RBD_EXPORT_EXE="$<TARGET_FILE:rbd-export>")
  add_dependencies(trainer_learning_test rbd-export)
  rbd_trainer_test(trainer_hgn_test)
  target_compile_definitions(trainer_hgn_test PRIVATE RBD_TRAIN_EXE="$<TARGET_FILE:rbd-train>"
                                                      RBD_EVAL_EXE="$<TARGET_FILE:rbd-eval>")
  add_dependencies(trainer_hgn_test rbd-train rbd-eval)
  rbd_trainer_test(trainer_chart_test)
  rbd_trainer_test(trainer_baseline_test)
  rbd_trainer_test(export_test)
  target_link_libraries(export_test PRIVATE rbd::exporter_torch rbd::datagen)
  add_test(NAME plot_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/trainer/plot_cli_test.sh $<TARGET_FILE:rbd-plot>)
  set_tests_properties(plot_cli PROPERTIES LABELS unit)
  add_test(NAME requantize_cli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/requantize_cli.sh ${CMAKE_BINARY_DIR}/bin ${CMAKE_BINARY_DIR}/tests)
  set_tests_properties(requantize_cli PROPERTIES LABELS unit)
  add_test(NAME import_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/import_cli.sh ${CMAKE_BINARY_DIR}/bin)
  set_tests_properties(import_cli PROPERTIES LABELS unit)
endif()

# The documented runtime example compiles with the flight flags and runs.
if(RBD_BUILD_HOST_TOOLS)
  add_executable(run_predict_example model/run_predict_example.cpp ${CMAKE_SOURCE_DIR}/docs/examples/predict_example.cpp)
  target_include_directories(run_predict_example PRIVATE unit)
  target_link_libraries(run_predict_example PRIVATE rbd::exporter_core)
  set_source_files_properties(${CMAKE_SOURCE_DIR}/docs/examples/predict_example.cpp PROPERTIES
    COMPILE_OPTIONS "${RBD_FLIGHT_COMPILE_OPTIONS};-Wno-double-promotion")
  add_test(NAME runtime_doc_example COMMAND run_predict_example)
  add_test(NAME runtime_doc_shows_the_example
    COMMAND ${CMAKE_COMMAND} -DDOC=${CMAKE_SOURCE_DIR}/docs/runtime.md
            -DEXAMPLE=${CMAKE_SOURCE_DIR}/docs/examples/predict_example.cpp
            -P ${CMAKE_CURRENT_SOURCE_DIR}/model/check_doc_example.cmake)
  set_tests_properties(runtime_doc_example runtime_doc_shows_the_example PROPERTIES LABELS unit)
endif()

# The runtime as a package (docs/porting.md): the consumer project outside
# the tree (examples/consumer) takes this build's runtime as an installed
# package, through add_subdirectory, and from this build's .deb (unpacked into
# a scratch root; also built with rbd.pc alone), and must reproduce the
# shipped prism model's golden dump bit for bit. On the host build with the
# tools (host-release) and on aarch64 under qemu-user.
if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND NOT RBD_SANITIZE AND
   ((NOT CMAKE_CROSSCOMPILING AND RBD_BUILD_HOST_TOOLS) OR CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64"))
  set(rbd_consumer_modes package deb)
  if(NOT CMAKE_CROSSCOMPILING)
    list(APPEND rbd_consumer_modes subdirectory)
  endif()
  set(rbd_consumer_toolchain "")
  if(CMAKE_TOOLCHAIN_FILE)
    set(rbd_consumer_toolchain ${CMAKE_TOOLCHAIN_FILE})
  endif()
  foreach(mode IN LISTS rbd_consumer_modes)
    set(name consumer_${mode}_${CMAKE_SYSTEM_PROCESSOR})
    add_test(NAME ${name}
      COMMAND ${CMAKE_COMMAND} -DRBD_BUILD=${PROJECT_BINARY_DIR} -DCONSUMER=${PROJECT_SOURCE_DIR}/examples/consumer
              -DWORK=${CMAKE_CURRENT_BINARY_DIR}/${name} -DMODE=${mode} -DRBD_SOURCE=${PROJECT_SOURCE_DIR}
              -DGENERATOR=${CMAKE_GENERATOR} -DTOOLCHAIN=${rbd_consumer_toolchain} "-DEMULATOR=${rbd_emulator}"
              -DCXX=${CMAKE_CXX_COMPILER}
              -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
              -DFRAME0=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/prism_frame0.rgb
              -DFRAME1=${CMAKE_CURRENT_SOURCE_DIR}/golden/frames/prism_frame1.rgb -DSTATES=100
              -DEXPECTED=${CMAKE_CURRENT_SOURCE_DIR}/golden/expected/prism.int8.dump
              -P ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_test.cmake)
    set_tests_properties(${name} PROPERTIES LABELS "unit;package")
  endforeach()
endif()
