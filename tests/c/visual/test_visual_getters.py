"""The visual yaw's getters (hf_visual.h, hf_keyframe.h) follow the one getter style: HF_OK and the value the
binding reads, or HF_ERR_ARG for a NULL state, a NULL output or a status outside the table, with the output
left as it was. Compared: each getter's output against the binding's property and the set-up state."""
import ctypes
import math

import pytest

from hoverfuse.firmware_c.visual_binding import CKeyframeYaw, CVisualYaw
from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

OK, ERR_ARG = 0, 1
SCALARS = {"visual": (("yaw", ctypes.c_float), ("delta", ctypes.c_float), ("sigma", ctypes.c_float),
                      ("status", ctypes.c_int)),
           "keyframe": (("yaw", ctypes.c_float), ("delta", ctypes.c_float), ("sigma", ctypes.c_float),
                        ("status", ctypes.c_int), ("switched", ctypes.c_int), ("n_keys", ctypes.c_uint32))}


def _camera():
    return CameraModel(752, 480, 458.654, 457.296, 367.215, 248.375, distortion=(0.0, 0.0, 0.0, 0.0))


@pytest.fixture(scope="module", params=["visual", "keyframe"])
def tracker(request):
    mode = "paper" if request.param == "visual" else "improved"
    yaw = (CVisualYaw if mode == "paper" else CKeyframeYaw)(_camera(), VisualYawSettings(mode=mode), initial_yaw=0.25)
    return request.param, yaw


def test_scalar_getters_refuse_null_and_leave_the_output(tracker):
    module, vy = tracker
    for name, ctype in SCALARS[module]:
        fn = getattr(vy.c.lib, f"hf_{module}_get_{name}")
        out = ctype(7)
        assert fn(None, ctypes.byref(out)) == ERR_ARG and out.value == 7, name
        assert fn(vy._state, None) == ERR_ARG, name
        assert fn(vy._state, ctypes.byref(out)) == OK, name
    assert vy.c.get(f"hf_{module}_get_yaw", vy._state) == pytest.approx(0.25) == vy.yaw  # the set-up yaw
    assert math.isnan(vy.c.get(f"hf_{module}_get_sigma", vy._state)) or module == "keyframe"


def test_status_count_refuses_a_status_outside_the_table(tracker):
    module, vy = tracker
    fn = getattr(vy.c.lib, f"hf_{module}_get_status_count")
    count = ctypes.c_uint32(7)
    for status in (-1, 10, 99):
        assert fn(vy._state, status, ctypes.byref(count)) == ERR_ARG and count.value == 7
    assert fn(None, 0, ctypes.byref(count)) == ERR_ARG and fn(vy._state, 0, None) == ERR_ARG
    assert fn(vy._state, 0, ctypes.byref(count)) == OK and count.value == 0  # no frame yet


def test_counts_refuse_a_null_state_and_take_null_outputs(tracker):
    module, vy = tracker
    fn = getattr(vy.c.lib, f"hf_{module}_get_counts")
    extra = (None,) if module == "keyframe" else ()
    assert fn(None, None, None, None, None, *extra) == ERR_ARG
    assert fn(vy._state, None, None, None, None, *extra) == OK  # every output is optional
