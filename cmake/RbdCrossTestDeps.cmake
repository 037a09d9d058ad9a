# The unit tests' dependencies for a cross build: GoogleTest built from its
# sources with the cross compiler, and Eigen (header-only) from its own folder.
#
# A cross build never sees the host's /usr/include as a whole (see
# toolchains/linux-gnu-cross.cmake); these are the only host folders it
# gets, each one by name:
#   RBD_GOOGLETEST_SOURCE_DIR  GoogleTest sources (Debian: googletest package)
#   RBD_EIGEN_INCLUDE_DIR      Eigen's headers    (Debian: libeigen3-dev)
set(RBD_GOOGLETEST_SOURCE_DIR /usr/src/googletest CACHE PATH "GoogleTest sources, built with the cross compiler")
set(RBD_EIGEN_INCLUDE_DIR /usr/include/eigen3 CACHE PATH "Eigen's header folder (the one holding Eigen/)")

if(NOT EXISTS ${RBD_GOOGLETEST_SOURCE_DIR}/CMakeLists.txt)
  message(FATAL_ERROR "rbd: no GoogleTest sources in ${RBD_GOOGLETEST_SOURCE_DIR} "
                      "(install the googletest package, or set RBD_GOOGLETEST_SOURCE_DIR)")
endif()
if(NOT EXISTS ${RBD_EIGEN_INCLUDE_DIR}/Eigen/Core)
  message(FATAL_ERROR "rbd: no Eigen headers in ${RBD_EIGEN_INCLUDE_DIR} "
                      "(install libeigen3-dev, or set RBD_EIGEN_INCLUDE_DIR)")
endif()

set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
set(gtest_force_shared_crt OFF CACHE BOOL "" FORCE)
add_subdirectory(${RBD_GOOGLETEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)

if(NOT TARGET Eigen3::Eigen)
  add_library(Eigen3::Eigen INTERFACE IMPORTED)
  set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES ${RBD_EIGEN_INCLUDE_DIR})
endif()
