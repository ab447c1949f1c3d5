# hoverfuse C filter: a static library and a host example program.
#   make                     float build in build/float/
#   make PRECISION=double    double build in build/double/
#   make example-run         run the example on examples/hover.csv
PRECISION ?= float
CC ?= gcc
OPT ?= -O2
GEN := generated/$(PRECISION)
BUILD := build/$(PRECISION)
# -ffp-contract=off: no fused multiply-adds, so every target rounds the same way.
STRICT := -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror -ffp-contract=off
DEFS := $(if $(filter double,$(PRECISION)),-DHF_DOUBLE,)
CPPFLAGS := -I. -I$(GEN) $(DEFS)
OBJS := $(BUILD)/hf_ekf.o $(BUILD)/hf_kernels.o

.PHONY: all clean example-run
all: $(BUILD)/libhoverfuse.a $(BUILD)/hf_example

$(BUILD):
	mkdir -p $@

$(BUILD)/hf_ekf.o: hf_ekf.c hf_ekf.h $(GEN)/hf_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/hf_kernels.o: $(GEN)/hf_kernels.c $(GEN)/hf_kernels.h | $(BUILD)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -c $< -o $@

$(BUILD)/libhoverfuse.a: $(OBJS)
	$(AR) rcs $@ $^

$(BUILD)/hf_example: examples/hf_example.c $(BUILD)/libhoverfuse.a
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) $< $(BUILD)/libhoverfuse.a -lm -o $@

example-run: $(BUILD)/hf_example
	$(BUILD)/hf_example examples/hover.csv

clean:
	rm -rf build
