# Compiler flags of the flight runtime, in one place.
#
# Determinism: the runtime's float code must give the same bits on every
# compiler, optimisation level and CPU. That needs
#   - no fused multiply-add contraction  (-ffp-contract=off),
#   - no fast-math re-association          (-fno-fast-math),
#   - SSE arithmetic on x86, never x87     (-msse2 -mfpmath=sse on 32-bit x86),
#   - sqrt as one IEEE-754 instruction     (-fno-math-errno: no libm call for errno).
# Flight rules: no exceptions, no RTTI, warnings are errors.

# What code calling the runtime must be compiled with too, since the
# runtime's headers hold inline float code (rbd/linalg.h): the
# runtime target carries these as usage requirements (INTERFACE options of
# rbd::runtime, in the build tree, the installed package and rbd.pc).
set(RBD_DETERMINISM_OPTIONS -ffp-contract=off)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(i[3-6]86|x86)$")
  list(APPEND RBD_DETERMINISM_OPTIONS -msse2 -mfpmath=sse)
endif()

set(RBD_FLIGHT_COMPILE_OPTIONS
  ${RBD_DETERMINISM_OPTIONS}
  -fno-fast-math
  -fno-math-errno
  -fno-exceptions
  -fno-rtti
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
  -Wdouble-promotion -Wcast-align -Wold-style-cast
  -Werror
)

# Options for code that is not flight code but computes in the same float
# arithmetic as the runtime (tests comparing bits, host tools): the same
# contraction rule, so a host-side float expression is not silently fused.
set(RBD_HOST_FLOAT_OPTIONS -ffp-contract=off)
