# hoverfuse C filter as a CMake library: add_subdirectory(firmware_c) then link the target `hoverfuse`.
#   HOVERFUSE_DOUBLE=ON     the double-precision variant (generated/double)
#   HOVERFUSE_EXAMPLES=ON   also the host examples hf_example and hf_simple (default: only when this is
#                           the top-level project, so a firmware build that adds it gets the library alone)
# Cross-compiling for a Cortex-M4F: use your toolchain file, e.g. with
#   -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard (the float variant is float-pure).
cmake_minimum_required(VERSION 3.13)
project(hoverfuse C)

option(HOVERFUSE_DOUBLE "build the double-precision filter" OFF)
if(HOVERFUSE_DOUBLE)
  set(HF_GEN ${CMAKE_CURRENT_SOURCE_DIR}/generated/double)
else()
  set(HF_GEN ${CMAKE_CURRENT_SOURCE_DIR}/generated/float)
endif()

add_library(hoverfuse STATIC hf_ekf.c hf_trig.c ${HF_GEN}/hf_kernels.c
            hf_bias.c ${HF_GEN}/hf_bias_kernels.c)  # the bias-aware filter (hf_bias.h)
if(NOT HOVERFUSE_DOUBLE)  # the visual yaw (hf_visual.h) is float only
  target_sources(hoverfuse PRIVATE hf_visual.c hf_phasecorr.c hf_robust.c hf_camera.c hf_vmath.c hf_fft.c
                 hf_warp.c hf_texture.c)  # the improved mode's primitives
endif()
if(NOT HOVERFUSE_DOUBLE)  # the improved mode (hf_keyframe.h): the keyframe tracker and its levelling
  target_sources(hoverfuse PRIVATE hf_keyframe.c hf_level.c)
endif()
target_include_directories(hoverfuse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${HF_GEN})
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
  foreach(example hf_example hf_simple)
    add_executable(${example} examples/${example}.c)
    target_link_libraries(${example} PRIVATE hoverfuse)
    set_target_properties(${example} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_compile_options(${example} PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror)
  endforeach()
endif()
