"""Rendered floor views for a body pose: R_WC = R_WB R_BS, p_WC = p_WB + R_WB t_BS (752x480, fu = fv = 458,
(cu, cv) = (367, 248), ~1 m above the floor); the mountings the visual-yaw tests turn the camera through."""
import math

import numpy as np

from hoverfuse.pyref.evaluation import metrics as mt
from hoverfuse.pyref.sim.render import render_floor
from hoverfuse.pyref.vision.camera import CameraModel
from support.rotations import rx, ry, rz

MPT = 0.002                          # metres per texel
T_BS = (0.05, 0.02, -0.03)           # camera offset from the IMU (lever arm)
EUROC_DISTORTION = (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05)

DOWN = np.diag([1.0, -1.0, -1.0])                    # (a) looking down, camera y along body -y
MOUNTS = {
    "down": DOWN,
    "down_turned_90": DOWN @ rz(math.pi / 2),        # (b) the same turned 90 deg about the optical axis
    "down_tilted": rx(math.radians(4)) @ ry(math.radians(-3)) @ DOWN,  # a few degrees off body -z
    "down_turned_-115": DOWN @ rz(-2.0),
}


def make_camera(R_BS=DOWN, t=T_BS, width=752, height=480, cu=367.0, cv=248.0, distortion=(0.0, 0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3] = R_BS
    T[:3, 3] = t
    return CameraModel(width, height, 458.0, 458.0, cu, cv, T_BS=T, distortion=tuple(distortion))


def body_R(yaw, roll=0.0, pitch=0.0):
    return rz(yaw) @ ry(pitch) @ rx(roll)  # README: R = Rz(psi) Ry(theta) Rx(phi)


def quat_of(R):
    return mt.quat_from_rotmat(R)


def view(tex, cam, yaw, roll=0.0, pitch=0.0, p=(0.3, -0.2, 1.0), noise=0.0, rng=None, render_cam=None):
    R_WB = body_R(yaw, roll, pitch)
    img = render_floor(tex, render_cam or cam, R_WB @ cam.R_BS, np.asarray(p) + R_WB @ cam.T_BS[:3, 3], MPT)
    if noise:
        img = img + rng.normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)  # an 8-bit camera
