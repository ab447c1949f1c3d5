# hoverfuse C filter: a static library and two host example programs.
#   make                     float build in build/float/ (libhoverfuse.a, hf_example, hf_simple)
#   make PRECISION=double    double build in build/double/
#   make example-run         run the example on examples/hover.csv
#   make arm                 Cortex-M4F library in build/arm/ (arm-none-eabi-gcc), with sizes and stack use
#   make arm-check ARM_INPUTS=dir   bit-exactness program build/arm/hf_check.elf for QEMU mps2-an386
#   make arm-visual ARM_INPUTS=dir  the visual yaw over linked-in frames, build/arm/hf_visual_check.elf
PRECISION ?= float
CC ?= gcc
OPT ?= -O2
GEN := generated/$(PRECISION)
BUILD := build/$(PRECISION)
# -ffp-contract=off: no fused multiply-adds, so every target rounds the same way.
STRICT := -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror -ffp-contract=off
DEFS := $(if $(filter double,$(PRECISION)),-DHF_DOUBLE,)
CPPFLAGS := -I. -I$(GEN) $(DEFS)
# The visual yaw (float only): hf_visual.h and its units.
VIS_UNITS := hf_visual hf_phasecorr hf_robust hf_camera hf_vmath hf_fft hf_warp hf_texture
VIS_HEADERS := $(addsuffix .h,$(VIS_UNITS)) hf_trig.h hf_real.h
# the FFT's and the phase correlation's fast paths (included by their .c only)
VIS_HEADERS += hf_fft_m4.h hf_fft_vec.h hf_phasecorr_m4.h hf_phasecorr_vec.h
# the improved mode (hf_keyframe.h): the keyframe tracker and its levelling
VIS_UNITS += hf_keyframe hf_level
VIS_HEADERS += hf_keyframe.h hf_level.h
OBJS := $(BUILD)/hf_ekf.o $(BUILD)/hf_trig.o $(BUILD)/hf_kernels.o $(BUILD)/hf_bias.o $(BUILD)/hf_bias_kernels.o \
	$(if $(filter float,$(PRECISION)),$(addprefix $(BUILD)/,$(addsuffix .o,$(VIS_UNITS))))

.PHONY: all clean example-run arm arm-check arm-bench arm-visual
all: $(BUILD)/libhoverfuse.a $(BUILD)/hf_example $(BUILD)/hf_simple

$(BUILD):
	mkdir -p $@

$(BUILD)/hf_ekf.o: hf_ekf.c hf_ekf.h hf_real.h hf_trig.h $(GEN)/hf_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/hf_trig.o: hf_trig.c hf_trig.h hf_real.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/hf_kernels.o: $(GEN)/hf_kernels.c $(GEN)/hf_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/hf_bias.o: hf_bias.c hf_bias.h hf_ekf.h hf_real.h hf_trig.h $(GEN)/hf_bias_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/hf_bias_kernels.o: $(GEN)/hf_bias_kernels.c $(GEN)/hf_bias_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(addprefix $(BUILD)/,$(addsuffix .o,$(VIS_UNITS))): $(BUILD)/%.o: %.c $(VIS_HEADERS) | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/libhoverfuse.a: $(OBJS)
	$(AR) rcs $@ $^

$(BUILD)/hf_example: examples/hf_example.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

$(BUILD)/hf_simple: examples/hf_simple.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

example-run: $(BUILD)/hf_example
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
ARM_OBJS := $(ARM_BUILD)/hf_ekf.o $(ARM_BUILD)/hf_trig.o $(ARM_BUILD)/hf_kernels.o $(ARM_BUILD)/hf_bias.o \
	$(ARM_BUILD)/hf_bias_kernels.o
ARM_VIS_OBJS := $(addprefix $(ARM_BUILD)/,$(addsuffix .o,$(VIS_UNITS)))
# The visual yaw's per-frame loops (issue 12's instruction budget) at -O2 instead of -Os: the same float
# operations (no fast-math, no contraction), so the same bits; ARM_VIS_OPT=-Os for the smallest text.
ARM_VIS_HOT := hf_fft hf_phasecorr hf_visual hf_robust
ARM_VIS_OPT ?= -O2
$(addprefix $(ARM_BUILD)/,$(addsuffix .o,$(ARM_VIS_HOT))): ARM_UNIT_OPT := $(ARM_VIS_OPT)

$(ARM_BUILD):
	mkdir -p $@

$(ARM_BUILD)/hf_ekf.o: hf_ekf.c hf_ekf.h hf_real.h hf_trig.h generated/float/hf_kernels.h | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) -I. -Igenerated/float -c $< -o $@

$(ARM_BUILD)/hf_trig.o: hf_trig.c hf_trig.h hf_real.h | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) -I. -c $< -o $@

$(ARM_BUILD)/hf_kernels.o: generated/float/hf_kernels.c generated/float/hf_kernels.h | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) -I. -Igenerated/float -c $< -o $@

$(ARM_BUILD)/hf_bias.o: hf_bias.c hf_bias.h hf_ekf.h hf_real.h hf_trig.h generated/float/hf_bias_kernels.h | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) -I. -Igenerated/float -c $< -o $@

$(ARM_BUILD)/hf_bias_kernels.o: generated/float/hf_bias_kernels.c generated/float/hf_bias_kernels.h | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) -I. -Igenerated/float -c $< -o $@

$(ARM_VIS_OBJS): $(ARM_BUILD)/%.o: %.c $(VIS_HEADERS) | $(ARM_BUILD)
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_UNIT_OPT) -I. -c $< -o $@

$(ARM_BUILD)/libhoverfuse.a: $(ARM_OBJS) $(ARM_VIS_OBJS)
	$(ARM_AR) rcs $@ $^

arm: $(ARM_BUILD)/libhoverfuse.a
	$(ARM_SIZE) $(ARM_OBJS)
	@echo "stack (bytes) per function:"
	@cat $(ARM_BUILD)/hf_ekf.su $(ARM_BUILD)/hf_trig.su $(ARM_BUILD)/hf_kernels.su $(ARM_BUILD)/hf_bias.su \
		$(ARM_BUILD)/hf_bias_kernels.su

# The QEMU test programs: start-up, semihosting and a linker script for mps2-an386 (arm/).
ARM_INPUTS ?= $(ARM_BUILD)
ARM_LDFLAGS := $(ARM_CPU) -nostartfiles -T arm/mps2_an386.ld -Wl,--gc-sections --specs=nosys.specs

$(ARM_BUILD)/hf_check.elf: arm/check_main.c arm/startup.c arm/semihost.h $(ARM_INPUTS)/hf_check_inputs.h \
		$(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) -I. -Iarm -I$(ARM_INPUTS) arm/check_main.c arm/startup.c \
		$(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

arm-check: $(ARM_BUILD)/hf_check.elf

$(ARM_BUILD)/hf_bench.elf: arm/bench_main.c arm/startup.c arm/semihost.h $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) -I. -Iarm arm/bench_main.c arm/startup.c $(ARM_BUILD)/libhoverfuse.a \
		$(ARM_LDFLAGS) -lm -o $@

arm-bench: $(ARM_BUILD)/hf_bench.elf

# The visual yaw on QEMU: ARM_INPUTS holds hf_visual_inputs.h and hf_visual_frames.raw (see arm/visual_main.c).
$(ARM_BUILD)/hf_visual_frames.o: $(ARM_INPUTS)/hf_visual_frames.raw | $(ARM_BUILD)
	cd $(ARM_INPUTS) && arm-none-eabi-objcopy -I binary -O elf32-littlearm -B arm \
		--rename-section .data=.rodata,alloc,load,readonly,data,contents hf_visual_frames.raw $(abspath $@)

$(ARM_BUILD)/hf_visual_check.elf: arm/visual_main.c arm/startup.c arm/semihost.h $(ARM_INPUTS)/hf_visual_inputs.h \
		$(ARM_BUILD)/hf_visual_frames.o $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) -I. -Iarm -I$(ARM_INPUTS) arm/visual_main.c arm/startup.c $(ARM_BUILD)/hf_visual_frames.o \
		$(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

arm-visual: $(ARM_BUILD)/hf_visual_check.elf

# The keyframe tracker (improved mode) on QEMU: ARM_INPUTS holds hf_keyframe_inputs.h and hf_keyframe_frames.raw
# (see arm/keyframe_main.c; written by visual_binding.write_keyframe_arm_inputs).
$(ARM_BUILD)/hf_keyframe_frames.o: $(ARM_INPUTS)/hf_keyframe_frames.raw | $(ARM_BUILD)
	cd $(ARM_INPUTS) && arm-none-eabi-objcopy -I binary -O elf32-littlearm -B arm \
		--rename-section .data=.rodata,alloc,load,readonly,data,contents hf_keyframe_frames.raw $(abspath $@)

$(ARM_BUILD)/hf_keyframe_check.elf: arm/keyframe_main.c arm/startup.c arm/semihost.h \
		$(ARM_INPUTS)/hf_keyframe_inputs.h $(ARM_BUILD)/hf_keyframe_frames.o $(ARM_BUILD)/libhoverfuse.a
	$(ARM_CC) $(ARM_CFLAGS) -I. -Iarm -I$(ARM_INPUTS) arm/keyframe_main.c arm/startup.c \
		$(ARM_BUILD)/hf_keyframe_frames.o $(ARM_BUILD)/libhoverfuse.a $(ARM_LDFLAGS) -lm -o $@

.PHONY: arm-keyframe
arm-keyframe: $(ARM_BUILD)/hf_keyframe_check.elf
