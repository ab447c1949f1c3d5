# hoverfuse C filter as a CMake library: add_subdirectory(firmware_c) then link the target `hoverfuse`.
#   HOVERFUSE_DOUBLE=ON     the double-precision variant (ekf/ and bias/generated/double)
#   HOVERFUSE_EXAMPLES=ON   also the host examples hf_example, hf_simple and hf_bias_simple (default: only when this is
#                           the top-level project, so a firmware build that adds it gets the library alone)
# Cross-compiling for a Cortex-M4F: use your toolchain file, e.g. with
#   -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard (the float variant is float-pure).
cmake_minimum_required(VERSION 3.13)
project(hoverfuse C)

option(HOVERFUSE_DOUBLE "build the double-precision filter" OFF)
if(HOVERFUSE_DOUBLE)
  set(HF_PRECISION double)
else()
  set(HF_PRECISION float)
endif()

# The source lists: each module's sources.mk (the Makefile includes the same files). Only NAME := and
# NAME += lines; hf_manifest(DIR) sets each NAME to its files, prefixed with the module folder.
function(hf_manifest dir)
  file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/sources.mk lines REGEX "^[A-Z_]+ *[:+]= ")
  set(names "")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "#.*$" "" line "${line}")
    string(REGEX MATCH "^([A-Z_]+) *([:+])= *(.*)$" _ "${line}")
    set(name ${CMAKE_MATCH_1})
    separate_arguments(files UNIX_COMMAND "${CMAKE_MATCH_3}")
    if(CMAKE_MATCH_2 STREQUAL ":" OR NOT DEFINED value_${name})
      set(value_${name} "")
    endif()
    list(APPEND value_${name} ${files})
    list(APPEND names ${name})
  endforeach()
  list(REMOVE_DUPLICATES names)
  foreach(name IN LISTS names)
    if(name MATCHES "_GENERATED")
      list(TRANSFORM value_${name} PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/generated/${HF_PRECISION}/)
    else()
      list(TRANSFORM value_${name} PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/)
    endif()
    set(${name} ${value_${name}} PARENT_SCOPE)
  endforeach()
endfunction()
foreach(module common ekf bias visual)
  hf_manifest(${module})
endforeach()

add_library(hoverfuse STATIC ${COMMON_SOURCES} ${EKF_SOURCES} ${EKF_GENERATED}
            ${BIAS_SOURCES} ${BIAS_GENERATED})  # the bias-aware filter (hf_bias.h)
if(NOT HOVERFUSE_DOUBLE)  # the visual yaw (hf_visual.h, hf_keyframe.h) is float only
  target_sources(hoverfuse PRIVATE ${VISUAL_SOURCES})
endif()
target_include_directories(hoverfuse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/common
                           ${CMAKE_CURRENT_SOURCE_DIR}/ekf ${CMAKE_CURRENT_SOURCE_DIR}/bias
                           ${CMAKE_CURRENT_SOURCE_DIR}/visual
                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/ekf/generated/${HF_PRECISION}
                           ${CMAKE_CURRENT_SOURCE_DIR}/bias/generated/${HF_PRECISION})
set_target_properties(hoverfuse PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(HOVERFUSE_DOUBLE)
  target_compile_definitions(hoverfuse PUBLIC HF_DOUBLE)
endif()
# -ffp-contract=off: no fused multiply-adds, whose placement differs between compilers and targets, so
# every build rounds every product and sum separately and the float filter is bit-identical across them.
target_compile_options(hoverfuse PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror
                                         -ffp-contract=off)
find_library(HF_LIBM m)
if(HF_LIBM)
  target_link_libraries(hoverfuse PUBLIC ${HF_LIBM})
endif()

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(HF_TOP_LEVEL ON)
else()
  set(HF_TOP_LEVEL OFF)
endif()
option(HOVERFUSE_EXAMPLES "build the host examples" ${HF_TOP_LEVEL})
if(HOVERFUSE_EXAMPLES)
  foreach(example hf_example hf_simple hf_bias_simple)
    add_executable(${example} examples/${example}.c)
    target_link_libraries(${example} PRIVATE hoverfuse)
    set_target_properties(${example} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_compile_options(${example} PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror)
  endforeach()
endif()
