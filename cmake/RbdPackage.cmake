# CPack: `cpack` in a build directory writes rbd-runtime-dev_<version>_<arch>.deb
# with the install component "runtime" only (cmake/RbdInstall.cmake), under
# /usr. The architecture is the build's: the host's (dpkg) or the cross
# target's (aarch64 -> arm64, arm -> armhf, riscv64).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME rbd-runtime-dev)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "rbd flight runtime: deterministic, allocation-free rigid-body dynamics inference (C++17 static library)")
set(CPACK_PACKAGE_CONTACT "rbd maintainers <rbd@localhost>")
set(CPACK_DEBIAN_PACKAGE_SECTION libdevel)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_CMAKE_PROJECTS "${PROJECT_BINARY_DIR};rbd;runtime;/")
set(CPACK_PACKAGE_DIRECTORY ${PROJECT_BINARY_DIR}/packages)

if(CMAKE_CROSSCOMPILING)
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
    set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
    set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE armhf)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^riscv64$")
    set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE riscv64)
  endif()
endif()
# Otherwise CPack asks dpkg for the host's architecture.

include(CPack)
