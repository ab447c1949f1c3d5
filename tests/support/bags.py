"""ROS bags written with rosbags' own writers from a simulated ASL sequence (ROS1 and ROS2)."""
from pathlib import Path

import cv2
import numpy as np
from rosbags.typesys import Stores, get_typestore

from hoverfuse.pyref.datasets import asl


class BagWriter:
    """A ROS1 or ROS2 writer with typed message constructors for the one typestore."""

    def __init__(self, path: Path, ros: int):
        self.ros = ros
        if ros == 1:
            from rosbags.rosbag1 import Writer
            self.ts, self.writer = get_typestore(Stores.ROS1_NOETIC), Writer(path)
        else:
            from rosbags.rosbag2 import Writer
            self.ts, self.writer = get_typestore(Stores.ROS2_HUMBLE), Writer(path, version=9)
        self.T = self.ts.types
        self.conns = {}

    def __enter__(self):
        self.writer.open()
        return self

    def __exit__(self, *exc):
        self.writer.close()

    def header(self, t_ns: int, frame="base"):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=int(t_ns // 10**9), nanosec=int(t_ns % 10**9))
        if self.ros == 1:
            return self.T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def write(self, topic: str, msgtype: str, t_ns: int, msg=None, raw: bytes | None = None) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.ts)
        if raw is None:
            raw = (self.ts.serialize_ros1 if self.ros == 1 else self.ts.serialize_cdr)(msg, msgtype)
        self.writer.write(self.conns[topic], int(t_ns), raw)

    def vec3(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def imu(self, t_ns, gyro, acc):
        T = self.T
        return T["sensor_msgs/msg/Imu"](
            header=self.header(t_ns), orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.full(9, -1.0), angular_velocity=self.vec3(gyro),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=self.vec3(acc),
            linear_acceleration_covariance=np.zeros(9))

    def image(self, t_ns, img, encoding="mono8"):
        if encoding != "mono8":
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR if encoding == "bgr8" else cv2.COLOR_GRAY2RGB)
        h, w = img.shape[:2]
        return self.T["sensor_msgs/msg/Image"](header=self.header(t_ns, "cam"), height=h, width=w, encoding=encoding,
                                               is_bigendian=0, step=img.strides[0],
                                               data=np.ascontiguousarray(img).ravel())

    def compressed(self, t_ns, data: bytes, fmt="mono8; png compressed"):
        return self.T["sensor_msgs/msg/CompressedImage"](header=self.header(t_ns, "cam"), format=fmt,
                                                         data=np.frombuffer(data, np.uint8))

    def pose(self, t_ns, p, q_wxyz):
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                           orientation=T["geometry_msgs/msg/Quaternion"](
                                               w=q_wxyz[0], x=q_wxyz[1], y=q_wxyz[2], z=q_wxyz[3]))
        return T["geometry_msgs/msg/PoseStamped"](header=self.header(t_ns, "world"), pose=pose)

    def camera_info(self, t_ns, cam):
        K = np.array([cam.fu, 0, cam.cu, 0, cam.fv, cam.cv, 0, 0, 1], float)
        kw = dict(header=self.header(t_ns, "cam"), height=cam.height, width=cam.width,
                  distortion_model="plumb_bob", binning_x=0, binning_y=0,
                  roi=self.T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                                 do_rectify=False))
        arrays = dict(D=np.array(cam.distortion, float), K=K, R=np.eye(3).ravel(),
                      P=np.hstack([K.reshape(3, 3), np.zeros((3, 1))]).ravel())
        kw.update(arrays if self.ros == 1 else {k.lower(): v for k, v in arrays.items()})
        return self.T["sensor_msgs/msg/CameraInfo"](**kw)


def write_bag(seq_dir, path, ros=1, images="mono8", groundtruth=True, camera_info=False, imu_order=None,
              corrupt_frame=None, skip_topics=()):
    """The sequence as a bag. ``images``: "mono8", "bgr8", "rgb8", "png" (CompressedImage) or None;
    ``imu_order``: the order IMU messages are written in (default by time); ``corrupt_frame``: index of a
    frame whose message carries garbage instead of an image."""
    seq = asl.read_sequence(seq_dir)
    path = Path(path)
    with BagWriter(path, ros) as w:
        order = range(len(seq.imu.t_ns)) if imu_order is None else imu_order
        if "imu" not in skip_topics:
            t_rec = seq.imu.t_ns
            for i, k in enumerate(order):  # recorded in this order, 1 ms after the stamp of that position
                t = int(seq.imu.t_ns[k])
                w.write("/imu0", "sensor_msgs/msg/Imu", int(t_rec[min(i, len(t_rec) - 1)]) + 1_000_000 + i,
                        w.imu(t, seq.imu.gyro[k], seq.imu.accel[k]))
        if images is not None:
            _write_frames(w, seq, images, corrupt_frame)
        if camera_info:
            w.write("/cam0/camera_info", "sensor_msgs/msg/CameraInfo", int(seq.cam.t_ns[0]),
                    w.camera_info(int(seq.cam.t_ns[0]), seq.cam.camera))
        if groundtruth:
            gt = seq.groundtruth
            for t, p, q in zip(gt.t_ns.tolist(), gt.position, gt.q):
                w.write("/groundtruth", "geometry_msgs/msg/PoseStamped", t, w.pose(t, p, q))
    return path


def _write_frames(w, seq, images, corrupt_frame):
    for i, (t, f) in enumerate(zip(seq.cam.t_ns.tolist(), seq.cam.files)):
        if images == "png":
            data = b"not an image" if i == corrupt_frame else f.read_bytes()
            w.write("/cam0/image_raw/compressed", "sensor_msgs/msg/CompressedImage", t, w.compressed(t, data))
            continue
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        msg = w.image(t, img, images)
        if i == corrupt_frame:
            msg.data = msg.data[: len(msg.data) // 2]  # truncated pixels
        w.write("/cam0/image_raw", "sensor_msgs/msg/Image", t, msg)
