# bias/: the bias-aware filter (hf_bias.h). Paths relative to this folder; the GENERATED lists are
# codegen's kernels, relative to generated/<precision>/. Needs common/.
BIAS_SOURCES := hf_bias.c
BIAS_HEADERS := hf_bias.h
BIAS_GENERATED := hf_bias_kernels.c
BIAS_GENERATED_HEADERS := hf_bias_kernels.h
