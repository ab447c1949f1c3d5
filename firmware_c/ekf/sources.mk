# ekf/: the paper's 4-state filter (hf_ekf.h). Paths relative to this folder; the GENERATED lists are
# codegen's kernels, relative to generated/<precision>/. Needs common/.
EKF_SOURCES := hf_ekf.c
EKF_HEADERS := hf_ekf.h
EKF_GENERATED := hf_kernels.c
EKF_GENERATED_HEADERS := hf_kernels.h
