"""Sequences damaged on purpose, for the tests of bad data."""
import shutil

import cv2
import numpy as np

from hoverfuse.pyref.datasets import asl


def corrupt(seq_dir, out_dir):
    """A copy of the sequence with a missing frame, a black frame, NaN IMU rows and a 0.3 s IMU gap."""
    shutil.copytree(seq_dir, out_dir)
    cam = asl.read_camera(out_dir / "mav0" / "cam0")
    cam.files[5].unlink()
    cv2.imwrite(str(cam.files[9]), np.zeros((cam.camera.height, cam.camera.width), np.uint8))
    imu_csv = out_dir / "mav0" / "imu0" / "data.csv"
    lines = imu_csv.read_text().splitlines()
    for i in (100, 101, 500):
        fields = lines[i].split(",")
        fields[1] = "nan"
        lines[i] = ",".join(fields)
    del lines[1000:1060]  # 60 samples = 0.3 s > dt_max
    imu_csv.write_text("\n".join(lines) + "\n")
