# hoverfuse C filter: a static library and three host example programs.
#   make                     float build in build/float/ (libhoverfuse.a, hf_example, hf_simple, hf_bias_simple)
#   make PRECISION=double    double build in build/double/
#   make example-run         run the example on examples/hover.csv (a checked-in 2 s simulated hover)
#   make arm                 Cortex-M4F library in build/arm/ (arm-none-eabi-gcc), with sizes and stack use
#   make arm-check ARM_INPUTS=dir   bit-exactness program build/arm/hf_check.elf for QEMU mps2-an386
#   make arm-visual ARM_INPUTS=dir  the visual yaw over linked-in frames, build/arm/hf_visual_check.elf
PRECISION ?= float
CC ?= gcc
OPT ?= -O2
BUILD := build/$(PRECISION)
# -ffp-contract=off: no fused multiply-adds, so every target rounds the same way.
STRICT := -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror -ffp-contract=off
DEFS := $(if $(filter double,$(PRECISION)),-DHF_DOUBLE,)

# The source lists: one manifest per module (common/ ekf/ bias/ visual/, each its sources.mk); the visual
# yaw is float only. Everything below derives from them, so a new .c is one line in its module's manifest.
include common/sources.mk ekf/sources.mk bias/sources.mk visual/sources.mk
# module sources and headers, with their folder: $(call hf_files,DIR,LIST)
hf_files = $(addprefix $(1)/,$(2))
# the library's sources for a precision: $(call hf_sources,PRECISION)
hf_sources = $(call hf_files,common,$(COMMON_SOURCES)) $(call hf_files,ekf,$(EKF_SOURCES)) \
	$(call hf_files,ekf/generated/$(1),$(EKF_GENERATED)) $(call hf_files,bias,$(BIAS_SOURCES)) \
	$(call hf_files,bias/generated/$(1),$(BIAS_GENERATED))
hf_headers = $(call hf_files,common,$(COMMON_HEADERS)) $(call hf_files,ekf,$(EKF_HEADERS)) \
	$(call hf_files,ekf/generated/$(1),$(EKF_GENERATED_HEADERS)) $(call hf_files,bias,$(BIAS_HEADERS)) \
	$(call hf_files,bias/generated/$(1),$(BIAS_GENERATED_HEADERS)) hoverfuse.h
VIS_SOURCES := $(call hf_files,visual,$(VISUAL_SOURCES))
VIS_HEADERS := $(call hf_files,visual,$(VISUAL_HEADERS))
# include directories: this folder (hoverfuse.h), each module's and the precision's generated kernels
hf_includes = -I. -Icommon -Iekf -Ibias -Ivisual -Iekf/generated/$(1) -Ibias/generated/$(1)
CPPFLAGS := $(call hf_includes,$(PRECISION)) $(DEFS)
# objects by file name (build/<precision>/hf_ekf.o, ...), each with a rule naming its source
hf_objs = $(addprefix $(2)/,$(notdir $(1:.c=.o)))
SOURCES := $(call hf_sources,$(PRECISION)) $(if $(filter float,$(PRECISION)),$(VIS_SOURCES))
HEADERS := $(call hf_headers,$(PRECISION)) $(VIS_HEADERS)
OBJS := $(call hf_objs,$(SOURCES),$(BUILD))

.PHONY: all clean example-run arm arm-check arm-bench arm-visual
all: $(BUILD)/libhoverfuse.a $(BUILD)/hf_example $(BUILD)/hf_simple $(BUILD)/hf_bias_simple

$(BUILD):
	mkdir -p $@

$(foreach src,$(SOURCES),$(eval $(call hf_objs,$(src),$(BUILD)): $(src)))
$(OBJS): $(HEADERS) | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $(filter %.c,$^) -o $@

$(BUILD)/libhoverfuse.a: $(OBJS)
	$(AR) rcs $@ $^

$(BUILD)/hf_example: examples/hf_example.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

$(BUILD)/hf_simple: examples/hf_simple.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

$(BUILD)/hf_bias_simple: examples/hf_bias_simple.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

example-run: $(BUILD)/hf_example examples/hover.csv
	$(BUILD)/hf_example examples/hover.csv

clean:
	rm -rf build

# Cortex-M4F (float only). -ffunction-sections lets the linker drop unused entry points;
# -fstack-usage writes a .su file per object (stack bytes of each function), -fcallgraph-info a .ci
# call graph with them (bench/c_filter.py sums the worst chain). -fno-math-errno: sqrtf
# becomes the single vsqrt.f32 instruction (same result; the filter never reads errno).
ARM_CC ?= arm-none-eabi-gcc
ARM_AR ?= arm-none-eabi-ar
ARM_SIZE ?= arm-none-eabi-size
ARM_BUILD ?= build/arm
ARM_CPU := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_CFLAGS := $(STRICT) $(ARM_CPU) -Os -fno-math-errno -ffunction-sections -fdata-sections -fstack-usage \
	-fcallgraph-info=su
ARM_SOURCES := $(call hf_sources,float)
ARM_OBJS := $(call hf_objs,$(ARM_SOURCES),$(ARM_BUILD))
ARM_VIS_OBJS := $(call hf_objs,$(VIS_SOURCES),$(ARM_BUILD))
ARM_INCLUDES := $(call hf_includes,float)
# The visual yaw's per-frame loops at -O2 instead of -Os: the same float operations (no fast-math, no
# contraction), so the same bits; ARM_VIS_OPT=-Os for the smallest text.
ARM_VIS_HOT := hf_fft hf_phasecorr hf_visual hf_robust
ARM_VIS_OPT ?= -O2
$(addprefix $(ARM_BUILD)/,$(addsuffix .o,$(ARM_VIS_HOT))): ARM_UNIT_OPT := $(ARM_VIS_OPT)

$(ARM_BUILD):
	mkdir -p $@

$(foreach src,$(ARM_SOURCES) $(VIS_SOURCES),$(eval $(call hf_objs,$(src),$(ARM_BUILD)): $(src)))
$(ARM_OBJS): $(call hf_headers,float) | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_INCLUDES) -c $(filter %.c,$^) -o $@

$(ARM_VIS_OBJS): $(call hf_headers,float) $(VIS_HEADERS) | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_UNIT_OPT) $(ARM_INCLUDES) -c $(filter %.c,$^) -o $@

$(ARM_BUILD)/libhoverfuse.a: $(ARM_OBJS) $(ARM_VIS_OBJS)
	$(ARM_AR) rcs $@ $^

arm: $(ARM_BUILD)/libhoverfuse.a
	$(ARM_SIZE) $(ARM_OBJS)
	@echo "stack (bytes) per function:"
	@cat $(ARM_OBJS:.o=.su)

# The QEMU test programs: start-up, semihosting and a linker script for mps2-an386 (m4f/).
ARM_INPUTS ?= $(ARM_BUILD)
ARM_LDFLAGS := $(ARM_CPU) -nostartfiles -T m4f/mps2_an386.ld -Wl,--gc-sections --specs=nosys.specs

$(ARM_BUILD)/hf_check.elf: m4f/check_main.c m4f/startup.c m4f/semihost.h $(ARM_INPUTS)/hf_check_inputs.h \
		$(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_INCLUDES) -Im4f -I$(ARM_INPUTS) m4f/check_main.c m4f/startup.c \
		$(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

arm-check: $(ARM_BUILD)/hf_check.elf

$(ARM_BUILD)/hf_bench.elf: m4f/bench_main.c m4f/startup.c m4f/semihost.h $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_INCLUDES) -Im4f m4f/bench_main.c m4f/startup.c $(ARM_BUILD)/libhoverfuse.a \
		$(ARM_LDFLAGS) -lm -o $@

arm-bench: $(ARM_BUILD)/hf_bench.elf

# The visual yaw on QEMU: ARM_INPUTS holds hf_visual_inputs.h and hf_visual_frames.raw (see m4f/visual_main.c).
$(ARM_BUILD)/hf_visual_frames.o: $(ARM_INPUTS)/hf_visual_frames.raw | $(ARM_BUILD)
	cd $(ARM_INPUTS) && arm-none-eabi-objcopy -I binary -O elf32-littlearm -B arm \
		--rename-section .data=.rodata,alloc,load,readonly,data,contents hf_visual_frames.raw $(abspath $@)

$(ARM_BUILD)/hf_visual_check.elf: m4f/visual_main.c m4f/startup.c m4f/semihost.h $(ARM_INPUTS)/hf_visual_inputs.h \
		$(ARM_BUILD)/hf_visual_frames.o $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_INCLUDES) -Im4f -I$(ARM_INPUTS) m4f/visual_main.c m4f/startup.c $(ARM_BUILD)/hf_visual_frames.o \
		$(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

arm-visual: $(ARM_BUILD)/hf_visual_check.elf

# The keyframe tracker (improved mode) on QEMU: ARM_INPUTS holds hf_keyframe_inputs.h and hf_keyframe_frames.raw
# (see m4f/keyframe_main.c; written by visual_binding.write_keyframe_arm_inputs).
$(ARM_BUILD)/hf_keyframe_frames.o: $(ARM_INPUTS)/hf_keyframe_frames.raw | $(ARM_BUILD)
	cd $(ARM_INPUTS) && arm-none-eabi-objcopy -I binary -O elf32-littlearm -B arm \
		--rename-section .data=.rodata,alloc,load,readonly,data,contents hf_keyframe_frames.raw $(abspath $@)

$(ARM_BUILD)/hf_keyframe_check.elf: m4f/keyframe_main.c m4f/startup.c m4f/semihost.h \
		$(ARM_INPUTS)/hf_keyframe_inputs.h $(ARM_BUILD)/hf_keyframe_frames.o $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_INCLUDES) -Im4f -I$(ARM_INPUTS) m4f/keyframe_main.c m4f/startup.c \
		$(ARM_BUILD)/hf_keyframe_frames.o $(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

.PHONY: arm-keyframe
arm-keyframe: $(ARM_BUILD)/hf_keyframe_check.elf
