# common/: what every module uses. One source list, read by the Makefile (include), CMakeLists.txt and
# the Python bindings (manifest.py); paths relative to this folder; only NAME := and NAME += lines.
COMMON_SOURCES := hf_trig.c hf_heading_delay.c
COMMON_HEADERS := hf_real.h hf_status.h hf_trig.h hf_macros.h hf_heading_delay.h
