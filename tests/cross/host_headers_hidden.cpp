// Compiled in every Linux cross build: fails to compile if the host's system
// headers are visible. Each header below lives only in the host's
// /usr/include (installed by scripts/install-deps.sh), never in a cross
// sysroot; a cross build takes GoogleTest from its sources and Eigen from
// its own folder (cmake/RbdCrossTestDeps.cmake).
#if __has_include(<gtest/gtest.h>)
#error "host /usr/include is visible to the cross build (the host's GoogleTest headers)"
#endif
#if __has_include(<eigen3/Eigen/Core>)
#error "host /usr/include is visible to the cross build (Eigen through /usr/include)"
#endif
#if __has_include(<nlohmann/json.hpp>)
#error "host /usr/include is visible to the cross build (nlohmann-json)"
#endif
#if !__has_include(<cstdint>)
#error "the target's C++ library headers are missing"
#endif
