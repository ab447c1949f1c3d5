/* hoverfuse's precision switch: float by default, double with -DHF_DOUBLE. */
#ifndef HF_REAL_H
#define HF_REAL_H

#ifdef __cplusplus
extern "C" {
#endif

#ifdef HF_DOUBLE
typedef double hf_real;
#else
typedef float hf_real;
#endif

#ifdef __cplusplus
}
#endif

#endif
