# cmake -DNM=<nm> -DLIB=<archive> -P check_runtime_symbols.cmake
# cmake -DNM=<nm> -DELF=<image>   -P check_runtime_symbols.cmake
#
# LIB: fails if the archive's undefined symbols include heap allocation,
# exceptions, RTTI or libm transcendentals (the runtime uses its own detmath).
#
# ELF: a linked bare-metal image (firmware_examples/). Every symbol in it,
# defined or not, must be ours or on the allow-list below, where each entry
# says why it may be there; the forbidden symbols above fail it too.
# Run with the target's nm (CMAKE_NM of the build).
if(NOT NM OR (NOT LIB AND NOT ELF))
  message(FATAL_ERROR "usage: cmake -DNM=nm -DLIB=librbd_runtime.a|-DELF=app.elf -P check_runtime_symbols.cmake")
endif()

# Prefixes: operator new/delete (_Znw*, _Zna*, _Zdl*, _Zda*), exception
# machinery (__cxa_*, _Unwind_*, __gxx_personality*, Arm EHABI's
# __aeabi_unwind_cpp_pr*), RTTI (_ZTI*).
set(forbidden_prefixes "_Znw" "_Zna" "_Zdl" "_Zda" "__cxa_" "_Unwind_" "__gxx_personality" "__aeabi_unwind_cpp_pr" "_ZTI")
# Exact C names: allocation (also newlib's reentrant _malloc_r & co. and the
# sbrk behind them), and libm functions other than sqrt.
set(forbidden_names
  malloc calloc realloc free aligned_alloc posix_memalign memalign
  _malloc_r _calloc_r _realloc_r _free_r _sbrk sbrk _sbrk_r
  sin cos tan asin acos atan atan2 sincos exp exp2 expm1 log log2 log10 log1p pow
  sinh cosh tanh asinh acosh atanh cbrt hypot fma lgamma tgamma erf erfc frexp ldexp)

# What a firmware image may contain besides its own code (ELF mode).
set(allowed_in_image
  # Our code: the runtime, the golden checks, the board layer and the
  # application (C++ namespaces rbd, rbd_golden, rbd_board, rbd_firmware and
  # the anonymous namespaces of their files: nothing else in the image is
  # C++), with the function-local statics of their functions (_ZZ: the
  # kernel choice's state), the firmware's entry point, and its extern "C"
  # startup symbols.
  "^_ZZ?N?K?(3rbd|10rbd_golden|9rbd_board|12rbd_firmware|12_GLOBAL__N_1)"
  "^_Z17rbd_firmware_mainv$"
  "^rbd_(reset_handler|fault_handler|vector_table)$"
  # FlatBuffers' header-only reader and Verifier (the model loader), and the
  # model file and frames the image links in as constant data.
  "^_ZN?K?11flatbuffers"
  "^rbd_(model_bytes|model_end|model_size|frame0|frame1)$"
  # GCC's constant tables for switch statements.
  "^CSWTCH\\.[0-9]+$"
  # The linker script's section bounds and stack size.
  "^__(data_load_start|data_start|data_end|bss_start|bss_end|stack_bottom|stack_top|init_array_start|init_array_end)$"
  "^STACK_SIZE$"
  # libgcc's single-precision soft-float (Cortex-M3; IEEE 754, round to
  # nearest even, denormals) and int <-> float conversions. No double
  # helpers (__aeabi_d*, __*df*): the runtime computes in float only.
  "^__aeabi_(fadd|fsub|frsub|fmul|fdiv|cfcmpeq|cfcmple|cfrcmple|fcmp(eq|lt|le|ge|gt|un)|i2f|ui2f|l2f|ul2f|f2iz|f2uiz)$"
  "^__(add|sub|mul|div)sf3$"
  "^__(eq|ne|lt|le|gt|ge|cmp|unord)sf2$"
  "^__float(un)?(si|di)sf$"
  "^__fix(uns)?sfsi$"
  # libgcc's 64-bit integer division (the model verifier's shape arithmetic
  # is in uint64) and its divide-by-zero hooks: integer, no state.
  "^__aeabi_(uldivmod|ldiv0|idiv0)$"
  "^__udivmoddi4$"
  # newlib: the block fill/copy the compiler emits for zeroing and copying
  # structures (memmove for the attitude tracker's history, which shifts by
  # one frame in place), strncmp (FlatBuffers' file identifier check) and
  # strlen (the firmware's text output).
  "^mem(set|cpy|move)$"
  "^str(ncmp|len)$"
  # newlib's sqrtf (Cortex-M3, no FPU): the correctly rounded bit-by-bit
  # square root __ieee754_sqrtf behind a wrapper that sets errno for x < 0,
  # hence errno's accessor, the reentrancy structure holding it and fdlibm's
  # error-mode variable. None of them allocates.
  "^(sqrtf|__ieee754_sqrtf|__errno|_impure_ptr|impure_data|__fdlib_version)$"
)

if(ELF)
  set(target "${ELF}")
  execute_process(COMMAND ${NM} ${ELF} OUTPUT_VARIABLE listing RESULT_VARIABLE rc ERROR_VARIABLE err)
else()
  set(target "${LIB}")
  execute_process(COMMAND ${NM} --undefined-only ${LIB} OUTPUT_VARIABLE listing RESULT_VARIABLE rc ERROR_VARIABLE err)
endif()
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "nm failed on ${target}: ${err}")
endif()

set(found "")
set(unexpected "")
string(REPLACE "\n" ";" lines "${listing}")
foreach(line IN LISTS lines)
  string(STRIP "${line}" line)
  # "U name" (archive, undefined) or "[address] type name" (image).
  if(NOT line MATCHES "^([0-9a-fA-F]+ +)?[A-Za-z] +(.+)$")
    continue()
  endif()
  set(sym "${CMAKE_MATCH_2}")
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
  if(ELF)
    set(allowed FALSE)
    foreach(re IN LISTS allowed_in_image)
      if(base MATCHES "${re}")
        set(allowed TRUE)
        break()
      endif()
    endforeach()
    if(NOT allowed)
      list(APPEND unexpected "${sym}")
    endif()
  endif()
endforeach()
if(found)
  list(REMOVE_DUPLICATES found)
  message(FATAL_ERROR "${target} references forbidden symbols: ${found}")
endif()
if(unexpected)
  list(REMOVE_DUPLICATES unexpected)
  message(FATAL_ERROR "${target} contains symbols that are neither ours nor on the allow-list "
                      "of check_runtime_symbols.cmake: ${unexpected}")
endif()
if(ELF)
  message(STATUS "${ELF}: only the firmware's own code and allow-listed libgcc/newlib symbols")
else()
  message(STATUS "${LIB}: no heap, exception, RTTI or libm transcendental symbols")
endif()
