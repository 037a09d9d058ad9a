# cmake -DNM=<nm> -DLIB=<archive> -P check_runtime_symbols.cmake
# Fails if the archive's undefined symbols include heap allocation,
# exceptions, or libm transcendentals (the runtime uses its own detmath).
if(NOT NM OR NOT LIB)
  message(FATAL_ERROR "usage: cmake -DNM=nm -DLIB=librbd_runtime.a -P check_runtime_symbols.cmake")
endif()
execute_process(COMMAND ${NM} --undefined-only ${LIB}
  OUTPUT_VARIABLE undefined RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "nm failed on ${LIB}: ${err}")
endif()
# Prefixes: operator new/delete (_Znw*, _Zna*, _Zdl*, _Zda*), exception
# machinery (__cxa_*, _Unwind_*, __gxx_personality*), RTTI (_ZTI*).
set(forbidden_prefixes "_Znw" "_Zna" "_Zdl" "_Zda" "__cxa_" "_Unwind_" "__gxx_personality" "_ZTI")
# Exact C names: allocation, and libm functions other than sqrt.
set(forbidden_names
  malloc calloc realloc free aligned_alloc posix_memalign memalign
  sin cos tan asin acos atan atan2 sincos exp exp2 expm1 log log2 log10 log1p pow
  sinh cosh tanh asinh acosh atanh cbrt hypot fma lgamma tgamma erf erfc frexp ldexp)
set(found "")
string(REPLACE "\n" ";" lines "${undefined}")
foreach(line IN LISTS lines)
  string(STRIP "${line}" line)
  if(line MATCHES "^U +(.+)$")
    set(sym "${CMAKE_MATCH_1}")
    string(REGEX REPLACE "@.*$" "" base "${sym}")
    foreach(prefix IN LISTS forbidden_prefixes)
      string(FIND "${base}" "${prefix}" at)
      if(at EQUAL 0)
        list(APPEND found "${sym}")
      endif()
    endforeach()
    foreach(name IN LISTS forbidden_names)
      if(base STREQUAL name OR base STREQUAL "${name}f" OR base STREQUAL "${name}l")
        list(APPEND found "${sym}")
      endif()
    endforeach()
  endif()
endforeach()
if(found)
  list(REMOVE_DUPLICATES found)
  message(FATAL_ERROR "${LIB} references forbidden symbols: ${found}")
endif()
message(STATUS "${LIB}: no heap, exception, RTTI or libm transcendental symbols")
