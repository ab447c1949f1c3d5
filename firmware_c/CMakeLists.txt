# hoverfuse C filter as a CMake library: add_subdirectory(firmware_c) then link the target `hoverfuse`.
#   HOVERFUSE_DOUBLE=ON   the double-precision variant (generated/double)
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
