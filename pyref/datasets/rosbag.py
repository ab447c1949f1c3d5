"""ROS bags (ROS1 ``.bag``, ROS2 folders) into ASL sequences, with ``rosbags`` (pure Python, no ROS needed).

- IMU: ``sensor_msgs/Imu`` (angular_velocity, linear_acceleration).
- Frames: ``sensor_msgs/Image`` (mono8, mono16, rgb8, bgr8, rgba8, bgra8, yuv422; :data:`RAW_ENCODINGS`) or
  ``CompressedImage`` (PNG or JPEG), written as 8-bit grey PNGs (lossless, so a raw mono8 or PNG-compressed
  frame keeps its pixels; colour becomes OpenCV's grey, yuv422 its luma Y, 16 bits their high byte:
  :func:`to_grey8`). Any other encoding or compressed format stops the conversion with an error naming it.
- Ground truth: ``geometry_msgs/PoseStamped``, ``TransformStamped`` or ``nav_msgs/Odometry`` (the body's pose
  in the world).
- Camera calibration: a cam0 ``sensor.yaml`` (``--calibration``), else the first ``CameraInfo``, whose mounting
  is then assumed downward (camera x = body x, z = −body z) and said so in the report. The calibration's
  ``timeshift_cam_imu`` and ``line_delay`` (Kalibr's keys) go into the sequence's cam0 sensor.yaml. IMU noise: an imu0
  ``sensor.yaml`` (``--imu-calibration``), else EuRoC's ADIS16448 figures.

Topics are chosen by message type when one topic of the type exists. Times are the header stamps; within a
topic, messages out of stamp order are sorted (counted), a repeated stamp keeps the first (counted), and an
image that cannot be decoded keeps its index entry without a file, so ``hoverfuse run`` reports it as a
missing frame (counted here as ``corrupt_image``); a frame that is not the calibrated size stops the
conversion.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.vision.camera import CameraModel

IMU_TYPES = ("sensor_msgs/msg/Imu",)
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
GT_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped", "nav_msgs/msg/Odometry")
INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)
DOWNWARD = np.diag([1.0, -1.0, -1.0, 1.0])  # camera x = body x, y = −body y, z (optical axis) = −body z
EUROC_IMU = dict(gyroscope_noise_density=1.6968e-4, gyroscope_random_walk=1.9393e-5,
                 accelerometer_noise_density=2.0e-3, accelerometer_random_walk=3.0e-3)


class BagError(asl.SequenceError):
    """A bag that cannot become a sequence (missing or ambiguous topic, no calibration, …)."""


def is_bag(path) -> bool:
    p = Path(path)
    return (p.is_file() and p.suffix == ".bag") or (p.is_dir() and (p / "metadata.yaml").is_file())


@dataclass
class Topics:
    imu: str
    image: str | None
    groundtruth: str | None
    camera_info: str | None


def _pick(by_topic: dict, types: tuple, given: str | None, what: str, flag: str, required: bool) -> str | None:
    if given is not None:
        if given not in by_topic:
            known = ", ".join(sorted(by_topic)) or "none"
            raise BagError(f"{flag} {given}: no such topic in the bag (topics: {known})")
        if by_topic[given] not in types:
            raise BagError(f"{flag} {given} carries {by_topic[given]}, expected one of {', '.join(types)}")
        return given
    found = sorted(t for t, ty in by_topic.items() if ty in types)
    if len(found) > 1:
        raise BagError(f"several {what} topics ({', '.join(found)}): choose one with {flag}")
    if not found and required:
        raise BagError(f"no {what} topic ({' or '.join(types)}) in the bag; topics: "
                       f"{', '.join(f'{t} [{ty}]' for t, ty in sorted(by_topic.items())) or 'none'}")
    return found[0] if found else None


def choose_topics(by_topic: dict[str, str], imu=None, image=None, groundtruth=None) -> Topics:
    """The topics to read, from the flags or by message type (``by_topic``: topic -> message type)."""
    return Topics(imu=_pick(by_topic, IMU_TYPES, imu, "IMU", "--imu-topic", True),
                  image=_pick(by_topic, IMAGE_TYPES, image, "image", "--image-topic", False),
                  groundtruth=_pick(by_topic, GT_TYPES, groundtruth, "ground-truth", "--groundtruth-topic", False),
                  camera_info=_only(by_topic, INFO_TYPES))


def _only(by_topic: dict, types: tuple) -> str | None:
    found = [t for t, ty in by_topic.items() if ty in types]
    return found[0] if len(found) == 1 else None


def _stamp(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


# raw Image encodings: (channels, bytes per channel, cv2 conversion to grey or None)
RAW_ENCODINGS = {
    "mono8": (1, 1, None), "8UC1": (1, 1, None), "mono16": (1, 2, None), "16UC1": (1, 2, None),
    "rgb8": (3, 1, cv2.COLOR_RGB2GRAY), "bgr8": (3, 1, cv2.COLOR_BGR2GRAY),
    "rgba8": (4, 1, cv2.COLOR_RGBA2GRAY), "bgra8": (4, 1, cv2.COLOR_BGRA2GRAY),
    "yuv422": (2, 1, cv2.COLOR_YUV2GRAY_UYVY), "yuv422_yuy2": (2, 1, cv2.COLOR_YUV2GRAY_YUY2),
}
COMPRESSED_FORMATS = ("png", "jpeg", "jpg")


def to_grey8(img: np.ndarray) -> np.ndarray:
    """A 16-bit grey frame as 8 bits: the high byte (v >> 8), full scale to full scale, as OpenCV's 8-bit
    read of a 16-bit PNG. A sensor that uses fewer than 16 bits reads dark (counted as such by the run)."""
    return (img >> 8).astype(np.uint8) if img.dtype == np.uint16 else img


def _decode_compressed(msg, data: np.ndarray) -> np.ndarray | None:
    fmt = str(getattr(msg, "format", "") or "")
    if fmt and not any(k in fmt.lower() for k in COMPRESSED_FORMATS):
        raise BagError(f"CompressedImage format '{fmt}' is not supported (PNG or JPEG)")
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None or img.dtype not in (np.uint8, np.uint16):
        return None
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    return to_grey8(img)


def decode_image(msg, msgtype: str) -> np.ndarray | None:
    """The frame as uint8 grey, or None when its data cannot be decoded (short, corrupt). An encoding (or
    compressed format) not in RAW_ENCODINGS / PNG or JPEG raises BagError naming it."""
    data = np.asarray(msg.data, dtype=np.uint8)
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed(msg, data)
    if msg.encoding not in RAW_ENCODINGS:
        raise BagError(f"image encoding '{msg.encoding}' is not supported "
                       f"(supported: {', '.join(RAW_ENCODINGS)}; CompressedImage PNG or JPEG)")
    channels, size, code = RAW_ENCODINGS[msg.encoding]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or step < w * channels * size or data.size != h * step:
        return None
    rows = data.reshape(h, step)[:, :w * channels * size]
    if size == 2:
        big = bool(getattr(msg, "is_bigendian", 0))
        return to_grey8(np.ascontiguousarray(rows).view(">u2" if big else "<u2").astype(np.uint16))
    if code is None:
        return np.ascontiguousarray(rows)
    return cv2.cvtColor(np.ascontiguousarray(rows).reshape(h, w, channels), code)


@dataclass
class _Stream:
    """One topic's samples keyed by stamp, with the counts of what was reordered or dropped."""
    values: dict = field(default_factory=dict)
    last: int | None = None
    out_of_order: int = 0
    duplicate_stamp: int = 0

    def add(self, t: int, value) -> bool:
        if t in self.values:
            self.duplicate_stamp += 1
            return False
        if self.last is not None and t < self.last:
            self.out_of_order += 1
        self.last = t if self.last is None else max(self.last, t)
        self.values[t] = value
        return True

    def sorted(self):
        keys = sorted(self.values)
        return np.array(keys, dtype=np.int64), [self.values[k] for k in keys]

    def counts(self) -> dict:
        return {"out_of_order": self.out_of_order, "duplicate_stamp": self.duplicate_stamp}


def _read_yaml(path: Path) -> dict:
    try:
        text = "\n".join(ln for ln in Path(path).read_text().splitlines() if not ln.startswith("%"))
        data = yaml.safe_load(text) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f"{path}: cannot read: {exc}") from None
    if not isinstance(data, dict):
        raise BagError(f"{path}: not a sensor.yaml mapping")
    return data


def camera_from_info(msg, rate_hz: float) -> CameraModel:
    """Intrinsics from a CameraInfo; the mounting assumed downward (no transform in the message)."""
    K = [float(v) for v in msg.K] if hasattr(msg, "K") else [float(v) for v in msg.k]
    D = [float(v) for v in (msg.D if hasattr(msg, "D") else msg.d)]
    model = msg.distortion_model
    if model in ("plumb_bob", "rational_polynomial", ""):
        if any(abs(c) > 0 for c in D[4:]):
            raise BagError(f"CameraInfo: {model} with k3 or higher is not supported; give --calibration")
        dist_model, dist = "radial-tangential", tuple((D + [0.0] * 4)[:4])
    elif model in ("equidistant", "fisheye"):
        dist_model, dist = "equidistant", tuple((D + [0.0] * 4)[:4])
    else:
        raise BagError(f"CameraInfo: distortion model '{model}' is not supported; give --calibration")
    return CameraModel(int(msg.width), int(msg.height), K[0], K[4], K[2], K[5], T_BS=DOWNWARD.copy(),
                       distortion_model=dist_model, distortion=dist, rate_hz=rate_hz)


def imu_sensor(calibration: Path | None, rate_hz: float) -> asl.ImuSensor:
    data = _read_yaml(calibration) if calibration else {}
    values = {k: float(data.get(k, v)) for k, v in EUROC_IMU.items()}
    T = data.get("T_BS")
    T = np.eye(4) if T is None else np.asarray(T["data"] if isinstance(T, dict) else T, float).reshape(4, 4)
    return asl.ImuSensor(rate_hz=float(data.get("rate_hz", rate_hz)), T_BS=T, **values)


def _rate(t_ns: np.ndarray, default: float) -> float:
    return 1e9 / float(np.median(np.diff(t_ns))) if len(t_ns) > 1 else default


def _pose(msg, msgtype: str):
    if msgtype.endswith("PoseStamped"):
        p, o = msg.pose.position, msg.pose.orientation
    elif msgtype.endswith("TransformStamped"):
        p, o = msg.transform.translation, msg.transform.rotation
    else:  # Odometry
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
    return [p.x, p.y, p.z, o.w, o.x, o.y, o.z]


class _Converter:
    """One pass over the chosen topics, writing frames as they come and keeping the rest in memory."""

    def __init__(self, out: Path, topics: Topics):
        self.out, self.topics = out, topics
        self.imu, self.frames, self.gt = _Stream(), _Stream(), _Stream()
        self.info = None
        self.corrupt = 0
        self.data_dir = asl.mav0_dir(out) / "cam0" / "data"
        self.data_dir.mkdir(parents=True, exist_ok=True)

    def take(self, topic: str, msgtype: str, msg) -> None:
        t = self.topics
        if topic == t.imu:
            w, a = msg.angular_velocity, msg.linear_acceleration
            self.imu.add(_stamp(msg), [w.x, w.y, w.z, a.x, a.y, a.z])
        elif topic == t.image:
            stamp = _stamp(msg)
            if stamp in self.frames.values:
                self.frames.add(stamp, None)  # counted as a duplicate, the first kept
                return
            img = decode_image(msg, msgtype)
            name = f"{stamp}.png"
            if img is None:
                self.corrupt += 1
            elif not cv2.imwrite(str(self.data_dir / name), img):
                raise BagError(f"{self.data_dir / name}: cannot write")
            self.frames.add(stamp, (name, None if img is None else img.shape))
        elif topic == t.groundtruth:
            self.gt.add(_stamp(msg), _pose(msg, msgtype))
        elif topic == t.camera_info and self.info is None:
            self.info = msg


def _open_reader(bag: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        return AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as exc:  # rosbags raises its own error types for unreadable bags
        raise BagError(f"{bag}: not a readable ROS bag: {exc}") from None


def _stream_messages(reader, topics: Topics, conv: _Converter, progress: bool) -> None:
    from hoverfuse.pyref import progress as progress_bars

    wanted = {t for t in (topics.imu, topics.image, topics.groundtruth, topics.camera_info) if t}
    conns = [c for c in reader.connections if c.topic in wanted]
    total = sum(c.msgcount for c in conns)
    with progress_bars.bar(total, "msg", progress) as bar:
        for conn, _, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception:  # a message that does not deserialize: an image is a counted skip
                if conn.topic != topics.image:
                    raise BagError(f"{conn.topic}: a {conn.msgtype} message cannot be deserialized") from None
                conv.corrupt += 1
                continue
            conv.take(conn.topic, conn.msgtype, msg)
            bar.update()


def convert(bag, out, imu_topic=None, image_topic=None, groundtruth_topic=None, calibration=None,
            imu_calibration=None, progress: bool = False, overwrite: bool = False) -> dict:
    """Write the bag as an ASL sequence into ``out``; return what was read, reordered and skipped."""
    bag, out = Path(bag), Path(out)
    if not is_bag(bag):
        raise BagError(f"{bag}: not a ROS1 .bag file or a ROS2 bag folder (with metadata.yaml)")
    if (out / "mav0").exists():
        if not overwrite:
            raise BagError(f"{out / 'mav0'} exists; remove it or choose another folder")
        shutil.rmtree(out / "mav0")
    with _open_reader(bag) as reader:
        by_topic = {c.topic: c.msgtype for c in reader.connections}
        topics = choose_topics(by_topic, imu_topic, image_topic, groundtruth_topic)
        conv = _Converter(out, topics)
        _stream_messages(reader, topics, conv, progress)
    return _write_sequence(bag, out, conv, calibration, imu_calibration)


def _write_sequence(bag: Path, out: Path, conv: _Converter, calibration, imu_calibration) -> dict:
    t_imu, rows = conv.imu.sorted()
    if len(t_imu) < 2:
        raise BagError(f"{bag}: {conv.topics.imu} has {len(t_imu)} message(s); at least 2 are needed")
    v = np.array(rows, dtype=np.float64)
    sensor = imu_sensor(imu_calibration, _rate(t_imu, 200.0))
    imu = asl.ImuData(t_ns=t_imu, gyro=v[:, :3], accel=v[:, 3:], sensor=sensor)
    asl.write_imu(out, imu)
    report = {"bag": str(bag), "topics": vars(conv.topics), "imu": {"samples": len(t_imu), **conv.imu.counts()}}
    if conv.topics.image is not None:
        report["frames"], report["camera"] = _write_frames(bag, out, conv, calibration)
    else:
        shutil.rmtree(asl.mav0_dir(out) / "cam0")
    if conv.topics.groundtruth is not None and conv.gt.values:
        t_gt, poses = conv.gt.sorted()
        p = np.array(poses, dtype=np.float64)
        q = p[:, 3:] / np.linalg.norm(p[:, 3:], axis=1, keepdims=True)
        asl.write_groundtruth(out, asl.GroundTruth(t_ns=t_gt, position=p[:, :3], q=q))
        report["groundtruth"] = {"poses": len(t_gt), **conv.gt.counts()}
    return report


def _write_frames(bag: Path, out: Path, conv: _Converter, calibration):
    t_f, entries = conv.frames.sorted()
    rate = _rate(t_f, 20.0)
    timing = None
    if calibration is not None:
        data = _read_yaml(calibration)
        camera = CameraModel.from_sensor_yaml(data)
        source = str(calibration)
        try:  # the time offset and the rolling shutter's line delay go over as they are (checked)
            timing = asl.camera_timing(calibration, data, camera.height,
                                       asl.frame_interval(t_f, camera.rate_hz))
        except asl.SequenceError as exc:
            raise BagError(str(exc)) from None
    elif conv.info is not None:
        camera = camera_from_info(conv.info, rate)
        source = f"{conv.topics.camera_info} (CameraInfo); mounting assumed downward: give --calibration for T_BS"
    else:
        raise BagError(f"{bag}: no camera calibration: give --calibration cam0/sensor.yaml or record CameraInfo")
    wrong = [e for e in entries if e[1] is not None and e[1] != (camera.height, camera.width)]
    if wrong:  # the calibration does not fit it: stop, as a wrong-size frame of an ASL sequence does
        (name, (h, w)), n = wrong[0], len(wrong)
        raise BagError(f"{bag}: {conv.topics.image} frame {name.removesuffix('.png')} ns is {w}x{h}, "
                       f"the calibration says {camera.width}x{camera.height} ({n} frame(s) of the wrong size)")
    asl.write_camera_index(out, t_f, [e[0] for e in entries], camera, timing)
    counts = {"frames": len(t_f), "corrupt_image": conv.corrupt, **conv.frames.counts()}
    return counts, source


# ----------------------------------------------------------------------------------------------- CLI

def add_bag_arguments(p) -> None:
    """The bag options `hoverfuse run` and `hoverfuse convert` share."""
    p.add_argument("--imu-topic", help="sensor_msgs/Imu topic (default: the only one)")
    p.add_argument("--image-topic", help="Image or CompressedImage topic (default: the only one)")
    p.add_argument("--groundtruth-topic",
                   help="PoseStamped, TransformStamped or Odometry topic (default: the only one)")
    p.add_argument("--calibration", type=Path, help="cam0 sensor.yaml (intrinsics, distortion, T_BS); "
                                                     "default: the bag's CameraInfo, mounted downward")
    p.add_argument("--imu-calibration", type=Path, help="imu0 sensor.yaml (noise densities); default EuRoC's")


def bag_options(args) -> dict:
    return dict(imu_topic=args.imu_topic, image_topic=args.image_topic, groundtruth_topic=args.groundtruth_topic,
                calibration=args.calibration, imu_calibration=args.imu_calibration)


def register(subparsers) -> None:
    p = subparsers.add_parser("convert", help="write a ROS1/ROS2 bag as an ASL sequence folder")
    p.add_argument("bag", help="ROS1 .bag file or ROS2 bag folder")
    p.add_argument("out", help="output folder (gets mav0/)")
    add_bag_arguments(p)
    output_folder.add_overwrite_argument(p, "convert")
    p.set_defaults(func=_main)


def _converted(entry: Path) -> bool:
    """An entry of OUT that convert writes (--overwrite replaces it)."""
    return entry.name == "mav0"


def _main(args) -> int:
    with output_folder.building(args.out, args.overwrite, "convert", _converted) as tmp:
        report = convert(args.bag, tmp, progress=True, **bag_options(args))
    frames = report.get("frames", {})
    print(f"{report['imu']['samples']} IMU samples, {frames.get('frames', 0)} frames "
          f"({frames.get('corrupt_image', 0)} corrupt), ground truth: "
          f"{report.get('groundtruth', {}).get('poses', 0)} poses -> {args.out}")
    if "camera" in report:
        print(f"camera calibration: {report['camera']}")
    return 0

