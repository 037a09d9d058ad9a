# Compiler flags of the flight runtime, in one place.
#
# Determinism: the runtime's float code must give the same bits on every
# compiler, optimisation level and CPU. That needs
#   - no fused multiply-add contraction  (-ffp-contract=off),
#   - no fast-math re-association          (-fno-fast-math),
#   - SSE arithmetic on x86, never x87     (-msse2 -mfpmath=sse on 32-bit x86),
#   - sqrt as one IEEE-754 instruction     (-fno-math-errno: no libm call for errno).
# Flight rules: no exceptions, no RTTI, warnings are errors.

set(RBD_FLIGHT_COMPILE_OPTIONS
  -ffp-contract=off
  -fno-fast-math
  -fno-math-errno
  -fno-exceptions
  -fno-rtti
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
  -Wdouble-promotion -Wcast-align -Wold-style-cast
  -Werror
)

if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(i[3-6]86|x86)$")
  list(APPEND RBD_FLIGHT_COMPILE_OPTIONS -msse2 -mfpmath=sse)
endif()

# Options for code that is not flight code but computes in the same float
# arithmetic as the runtime (tests comparing bits, host tools): the same
# contraction rule, so a host-side float expression is not silently fused.
set(RBD_HOST_FLOAT_OPTIONS -ffp-contract=off)
