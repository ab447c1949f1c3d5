# visual/: the visual yaw (float only). Paths relative to this folder. Needs common/.
# the paper mode (hf_visual.h) and its units
VISUAL_SOURCES := hf_visual.c hf_phasecorr.c hf_robust.c hf_camera.c hf_vmath.c hf_fft.c hf_warp.c hf_texture.c
VISUAL_HEADERS := hf_visual.h hf_phasecorr.h hf_robust.h hf_camera.h hf_vmath.h hf_fft.h hf_warp.h hf_texture.h
# the improved mode (hf_keyframe.h): the keyframe tracker and its levelling
VISUAL_SOURCES += hf_keyframe.c hf_level.c
VISUAL_HEADERS += hf_keyframe.h hf_level.h
# the FFT's and the phase correlation's fast paths (included by their .c only)
VISUAL_HEADERS += simd/hf_fft_m4.h simd/hf_fft_vec.h simd/hf_phasecorr_m4.h simd/hf_phasecorr_vec.h
