# cmake -DRBD_BUILD=<rbd build dir> -DCONSUMER=<examples/consumer> -DWORK=<scratch dir> -DMODE=<mode>
#       [-DTOOLCHAIN=<file>] [-DEMULATOR="qemu-... -L ..."] [-DRBD_SOURCE=<checkout>] [-DGENERATOR=Ninja]
#       -DMODEL=... -DFRAME0=... -DFRAME1=... -DSTATES=N -DEXPECTED=<golden dump> -P consumer_test.cmake
# Takes the runtime of one rbd build into the consumer project outside the
# tree, the way a flight project would, builds it, runs it (under the cross
# emulator if any) and compares its dump with the golden one, byte for byte.
#   MODE=package       cmake --install of the component "runtime" into WORK/prefix, then find_package(rbd)
#   MODE=subdirectory  add_subdirectory(RBD_SOURCE)
#   MODE=deb           cpack's .deb of that build, unpacked into WORK/root, then find_package(rbd) there;
#                      also checks that the package lists exactly the installed files, and builds the
#                      consumer a second time with the flags of rbd.pc alone (pkg-config).
cmake_minimum_required(VERSION 3.20)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    string(JOIN " " cmd ${ARGN})
    message(FATAL_ERROR "failed (${rc}): ${cmd}\n${out}\n${err}")
  endif()
  set(run_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
set(configure_args -S ${CONSUMER} -B ${WORK}/build -DCMAKE_BUILD_TYPE=Release)
if(GENERATOR)
  list(APPEND configure_args -G ${GENERATOR})
endif()
if(TOOLCHAIN)
  list(APPEND configure_args -DCMAKE_TOOLCHAIN_FILE=${TOOLCHAIN})
else()
  list(APPEND configure_args -DCMAKE_CXX_COMPILER=${CXX})
endif()

if(MODE STREQUAL "package")
  run(${CMAKE_COMMAND} --install ${RBD_BUILD} --component runtime --prefix ${WORK}/prefix)
  # rbd_DIR, not CMAKE_PREFIX_PATH: a cross toolchain re-roots package searches under its sysroot.
  list(APPEND configure_args -Drbd_DIR=${WORK}/prefix/lib/cmake/rbd)
elseif(MODE STREQUAL "subdirectory")
  list(APPEND configure_args -DRBD_CONSUME=subdirectory -DRBD_SOURCE_DIR=${RBD_SOURCE})
elseif(MODE STREQUAL "deb")
  run(cpack --config ${RBD_BUILD}/CPackConfig.cmake -B ${WORK}/packages)
  file(GLOB debs ${WORK}/packages/*.deb)
  list(LENGTH debs n)
  if(NOT n EQUAL 1)
    message(FATAL_ERROR "expected one .deb in ${WORK}/packages, found: ${debs}")
  endif()
  # The package's files (dpkg-deb -c) against those of an install to /usr.
  run(dpkg-deb -c ${debs})
  string(REGEX MATCHALL "\\./usr/[^\n]*[^/\n]\n" listed "${run_output}")
  string(REGEX REPLACE "\\./usr/([^\n]*)\n" "\\1" listed "${listed}")
  list(SORT listed)
  run(${CMAKE_COMMAND} --install ${RBD_BUILD} --component runtime --prefix ${WORK}/usr)
  file(GLOB_RECURSE installed RELATIVE ${WORK}/usr ${WORK}/usr/*)
  list(SORT installed)
  if(NOT "${listed}" STREQUAL "${installed}")
    message(FATAL_ERROR "the .deb lists\n  ${listed}\nbut the install has\n  ${installed}")
  endif()
  list(LENGTH installed files)
  message(STATUS "${debs}: the ${files} installed files, no more, no fewer")
  run(dpkg-deb -x ${debs} ${WORK}/root)
  list(APPEND configure_args -Drbd_DIR=${WORK}/root/usr/lib/cmake/rbd)
else()
  message(FATAL_ERROR "MODE must be package, subdirectory or deb, not '${MODE}'")
endif()

run(${CMAKE_COMMAND} ${configure_args})
run(${CMAKE_COMMAND} --build ${WORK}/build)
separate_arguments(emulator UNIX_COMMAND "${EMULATOR}")

function(check_dump program what)
  execute_process(COMMAND ${emulator} ${program} ${MODEL} ${FRAME0} ${FRAME1} ${STATES}
    OUTPUT_FILE ${WORK}/${what}.dump RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${program} failed (${rc}): ${err}")
  endif()
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${WORK}/${what}.dump ${EXPECTED} RESULT_VARIABLE diff)
  if(NOT diff EQUAL 0)
    message(FATAL_ERROR "${what}: ${WORK}/${what}.dump differs from the golden ${EXPECTED}")
  endif()
  message(STATUS "${what}: bit-identical to ${EXPECTED}")
endfunction()
check_dump(${WORK}/build/rbd-consumer "consumer (${MODE})")

if(MODE STREQUAL "deb")
  # The same program built with nothing but the compiler and rbd.pc.
  set(ENV{PKG_CONFIG_PATH} ${WORK}/root/usr/lib/pkgconfig)
  run(pkg-config --cflags --libs rbd)
  string(STRIP "${run_output}" pc_flags)
  separate_arguments(pc_flags UNIX_COMMAND "${pc_flags}")
  if(NOT "-ffp-contract=off" IN_LIST pc_flags)
    message(FATAL_ERROR "rbd.pc does not carry -ffp-contract=off: ${pc_flags}")
  endif()
  run(${CXX} -std=c++17 -O2 ${CONSUMER}/main.cpp ${pc_flags} -o ${WORK}/rbd-consumer-pc)
  check_dump(${WORK}/rbd-consumer-pc "consumer (pkg-config)")
endif()
