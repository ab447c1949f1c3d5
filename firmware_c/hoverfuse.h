/* hoverfuse: every public header in one include. A firmware adds the include directories common/, ekf/,
 * bias/, visual/ (the ones it copies), ekf/generated/<precision>/ and bias/generated/<precision>/, and this
 * folder for this header. The visual yaw is float only: with -DHF_DOUBLE only the filters are included. */
#ifndef HOVERFUSE_H
#define HOVERFUSE_H

#include "hf_real.h"
#include "hf_status.h"
#include "hf_trig.h"
#include "hf_heading_delay.h"

#include "hf_ekf.h"

#include "hf_bias.h"

#ifndef HF_DOUBLE
#include "hf_visual.h"
#include "hf_keyframe.h"
#endif

#endif /* HOVERFUSE_H */
