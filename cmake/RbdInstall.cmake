# Install rules of the flight runtime, all in the component "runtime", and
# the CMake package that finds it (docs/porting.md):
#   include/rbd/*.h                      the API (rbd/rbd.h is the C one; rbd/prediction_dump.h
#                                        the exact-hex dump of rbd-predict --dump)
#   lib/librbd_runtime.a
#   lib/cmake/rbd/rbd{Config,ConfigVersion,Targets*}.cmake   target rbd::runtime
#   lib/pkgconfig/rbd.pc
#   share/rbd/rbd_model.fbs              the model format's schema
# The version is the project's (the top-level project() call).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(RBD_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/rbd)

install(TARGETS rbd_runtime EXPORT rbdTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/runtime/include/rbd
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/runtime/schema/rbd_model.fbs
  DESTINATION ${CMAKE_INSTALL_DATADIR}/rbd COMPONENT runtime)
install(EXPORT rbdTargets NAMESPACE rbd:: DESTINATION ${RBD_INSTALL_CMAKEDIR} COMPONENT runtime)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/rbdConfig.cmake.in
  ${PROJECT_BINARY_DIR}/rbdConfig.cmake INSTALL_DESTINATION ${RBD_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API, so only the same minor is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rbdConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rbdConfig.cmake ${PROJECT_BINARY_DIR}/rbdConfigVersion.cmake
  DESTINATION ${RBD_INSTALL_CMAKEDIR} COMPONENT runtime)

# pkg-config: the same flags as the target's usage requirements; the prefix
# is found from the file's own place, so a package installed or unpacked
# under any root works as it is.
string(JOIN " " RBD_PC_CFLAGS ${RBD_DETERMINISM_OPTIONS})
file(RELATIVE_PATH RBD_PC_PREFIX_FROM_PCFILEDIR /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" RBD_PC_PREFIX_FROM_PCFILEDIR "${RBD_PC_PREFIX_FROM_PCFILEDIR}")
configure_file(${CMAKE_CURRENT_LIST_DIR}/rbd.pc.in ${PROJECT_BINARY_DIR}/rbd.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/rbd.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT runtime)
