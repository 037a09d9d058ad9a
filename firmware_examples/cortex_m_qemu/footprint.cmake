# cmake -DSIZE=<size> -DNM=<nm> -DELF=<image> -DLIB=<runtime archive> -DTARGET=<cpu> -P footprint.cmake
# Prints the memory footprint of the firmware image and of the runtime:
#   image           text/data/bss of the linked image (arm-none-eabi-size)
#   runtime archive text/data/bss summed over librbd_runtime.a (every function,
#                   used or not)
#   runtime linked  text of the runtime's functions and constants that the
#                   image keeps after --gc-sections (sum of nm symbol sizes),
#                   and of it the parts from the attitude filter and tracker
#                   and from the state fit (the symbols their archive members
#                   define)
foreach(v SIZE NM ELF LIB TARGET)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "footprint.cmake: ${v} is not set")
  endif()
endforeach()

function(berkeley_totals file out_text out_data out_bss)
  execute_process(COMMAND ${SIZE} -t ${file} OUTPUT_VARIABLE listing RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${SIZE} failed on ${file}")
  endif()
  # The last line is the total (-t), or the only line for an image.
  string(STRIP "${listing}" listing)
  string(REPLACE "\n" ";" lines "${listing}")
  list(GET lines -1 last)
  string(REGEX MATCH "^ *([0-9]+)[ \t]+([0-9]+)[ \t]+([0-9]+)" _ "${last}")
  set(${out_text} ${CMAKE_MATCH_1} PARENT_SCOPE)
  set(${out_data} ${CMAKE_MATCH_2} PARENT_SCOPE)
  set(${out_bss} ${CMAKE_MATCH_3} PARENT_SCOPE)
endfunction()

berkeley_totals(${ELF} image_text image_data image_bss)
berkeley_totals(${LIB} lib_text lib_data lib_bss)

execute_process(COMMAND ${NM} -S ${ELF} OUTPUT_VARIABLE listing)
string(REPLACE "\n" ";" lines "${listing}")
set(linked_text 0)
foreach(line IN LISTS lines)
  if(line MATCHES "^[0-9a-f]+ ([0-9a-f]+) [TtWwRr] _ZN?K?3rbd")
    math(EXPR linked_text "${linked_text} + 0x${CMAKE_MATCH_1}")
  endif()
endforeach()

# The names of the symbols that the archive members matching `pattern`
# define (nm prints "member.o:" before each member's symbols).
function(member_symbols pattern out)
  execute_process(COMMAND ${NM} -S --defined-only ${LIB} OUTPUT_VARIABLE listing)
  string(REPLACE "\n" ";" lines "${listing}")
  set(in_member FALSE)
  set(names "")
  foreach(line IN LISTS lines)
    if(line MATCHES "^([^ ]+\\.o(bj)?):$")
      if(CMAKE_MATCH_1 MATCHES "${pattern}")
        set(in_member TRUE)
      else()
        set(in_member FALSE)
      endif()
    elseif(in_member AND line MATCHES "^[0-9a-f]+ [0-9a-f]+ [TtWwRr] (.+)$")
      list(APPEND names "${CMAKE_MATCH_1}")
    endif()
  endforeach()
  set(${out} "${names}" PARENT_SCOPE)
endfunction()

# Sum of the image's symbol sizes whose names are in `names`.
function(linked_size names out)
  execute_process(COMMAND ${NM} -S ${ELF} OUTPUT_VARIABLE listing)
  string(REPLACE "\n" ";" lines "${listing}")
  set(total 0)
  foreach(line IN LISTS lines)
    if(line MATCHES "^[0-9a-f]+ ([0-9a-f]+) [TtWwRr] (.+)$")
      set(size ${CMAKE_MATCH_1})
      list(FIND names "${CMAKE_MATCH_2}" at)
      if(NOT at EQUAL -1)
        math(EXPR total "${total} + 0x${size}")
      endif()
    endif()
  endforeach()
  set(${out} ${total} PARENT_SCOPE)
endfunction()

member_symbols("attitude_(filter|tracker)" filter_names)
linked_size("${filter_names}" filter_text)
member_symbols("state_fit" fit_names)
linked_size("${fit_names}" fit_text)

function(row label text data bss)
  string(LENGTH "${label}" n)
  math(EXPR pad "44 - ${n}")
  string(REPEAT " " ${pad} spaces)
  foreach(v text data bss)
    string(LENGTH "${${v}}" len)
    math(EXPR p "8 - ${len}")
    string(REPEAT " " ${p} s_${v})
  endforeach()
  message("${label}${spaces}${s_text}${text}${s_data}${data}${s_bss}${bss}")
endfunction()

get_filename_component(elf_name ${ELF} NAME)
message("Footprint on ${TARGET}, bytes (arm-none-eabi-size, Berkeley format)")
row("" "text" "data" "bss")
row("image ${elf_name}" ${image_text} ${image_data} ${image_bss})
row("runtime archive librbd_runtime.a (all code)" ${lib_text} ${lib_data} ${lib_bss})
row("runtime code linked into the image" ${linked_text} "-" "-")
row("  of which the attitude filter and tracker" ${filter_text} "-" "-")
row("  of which the state fit" ${fit_text} "-" "-")
message("The image's text includes the int8 test model (tests/golden/models/test.int8.rbdm) and two frames as"
        " constant data; its bss holds 28 KiB shared by the golden checks' workspace and the predictor's arena,"
        " the 16 KiB static stack and the model check's buffers. The runtime itself has no data and no bss.")
