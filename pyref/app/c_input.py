"""`hoverfuse export-c-input SEQ DIR`: a sequence as the C host example's input (camera folder, IMU file).

With it, ``hf_example -c DIR DIR/imu.csv`` runs the filter and the visual yaw in C, without Python.

DIR gets what ``firmware_c/examples/hf_example.c`` reads:

- ``camera.txt``: one line, ``width height fu fv cu cv model k1 k2 p1 p2 k3``, R_BS's 9 entries row-major
  (model 0 radial-tangential, 1 equidistant), the camera as the pipeline gives it to the C (relative to the
  IMU, as ``asl.read_sequence`` re-expresses it), and the rolling shutter's readout in frame intervals
  (``line_delay`` x rows x frame rate; 0 for a global shutter), which improved mode undoes as ``hoverfuse
  run`` does;
- ``data.csv``: ``timestamp_ns,file`` per frame (on the IMU's clock: the stamp plus the cam0 sensor.yaml's
  ``timeshift_cam_imu`` and half its rolling-shutter readout, ``line_delay`` x rows, as ``hoverfuse run`` uses
  them), with one 8-bit binary PGM per frame (``00000.pgm``, …), or
  with ``--raw`` ``timestamp_ns`` lines and the frames one after the other in ``frames.raw``;
- ``imu.csv``: the sequence's ``mav0/imu0/data.csv`` as it is (hf_example's input format already).

The frames are decoded as ``hoverfuse run`` decodes them; one that cannot be read stops the export, named.
DIR follows every command's output rule (``pyref/output_folder.py``): a non-empty DIR needs ``--overwrite``,
which replaces what this command writes there and keeps the rest; nothing is half-written.
"""
from __future__ import annotations

import shutil
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from hoverfuse.pyref import output_folder
from hoverfuse.pyref.app import time_offset

FILES = ("camera.txt", "data.csv", "imu.csv", "frames.raw")  # and *.pgm: everything this command writes


def camera_line(camera, readout_frames: float = 0.0) -> str:
    """camera.txt's line for a pyref CameraModel: the HfCamera that visual_binding.c_camera gives the C, then
    the readout in frame intervals that improved mode undoes (0: a global shutter)."""
    values = [camera.width, camera.height, camera.fu, camera.fv, camera.cu, camera.cv,
              1 if camera.distortion_model == "equidistant" else 0,
              *(list(camera.distortion) + [0.0] * 5)[:5], *np.asarray(camera.R_BS, dtype=float).ravel(),
              readout_frames]
    return " ".join(str(int(v)) if i in (0, 1, 6) else repr(float(v)) for i, v in enumerate(values))


def pgm(frame: np.ndarray) -> bytes:
    """An 8-bit binary PGM (P5, maxval 255) of a uint8 grey frame."""
    h, w = frame.shape
    return f"P5\n{w} {h}\n255\n".encode() + np.ascontiguousarray(frame, dtype=np.uint8).tobytes()


def write_camera_dir(path, camera, t_ns, frames, raw: bool = False, readout_frames: float = 0.0) -> Path:
    """camera.txt, data.csv and the frames (an iterable of uint8 grey arrays, one per time in t_ns, written
    as they come) into the folder path (created if absent)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    (path / "camera.txt").write_text(camera_line(camera, readout_frames) + "\n")
    lines = []
    with open(path / "frames.raw", "wb") if raw else nullcontext() as dump:
        for i, (t, frame) in enumerate(zip(t_ns, frames, strict=True)):
            if raw:
                dump.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
                lines.append(f"{int(t)}")
            else:
                (path / f"{i:05d}.pgm").write_bytes(pgm(frame))
                lines.append(f"{int(t)},{i:05d}.pgm")
    (path / "data.csv").write_text("#timestamp [ns]" + ("" if raw else ",file") + "\n"
                                   + "".join(line + "\n" for line in lines))
    return path


def _exported(entry: Path) -> bool:
    """An entry of DIR that export-c-input writes (--overwrite replaces it)."""
    return entry.name in FILES or entry.name.endswith(".pgm")


def export(seq_dir, out, raw: bool = False, overwrite: bool = False) -> dict:
    """Write the sequence at seq_dir as hf_example's input folder out; returns what was written."""
    from hoverfuse.pyref.datasets import asl
    from hoverfuse.pyref.datasets.frames import read_frame

    out = Path(out)
    output_folder.check(out, overwrite, "export-c-input")  # before reading anything
    seq = asl.read_sequence(seq_dir, groundtruth=False)
    if seq.cam is None or len(seq.cam.t_ns) == 0:
        raise ValueError(f"{seq.root}: no camera frames (mav0/cam0) to export")
    with output_folder.building(out, overwrite, "export-c-input", _exported) as tmp:
        frames = (read_frame(seq.cam, i) for i in range(len(seq.cam.t_ns)))
        readout = time_offset.resolve_readout(seq.cam, None)[0]
        t_imu = time_offset.frame_times(seq.cam.t_ns, time_offset.resolve(seq.cam, None)[0], readout)
        write_camera_dir(tmp, seq.cam.camera, t_imu, frames, raw=raw,
                         readout_frames=time_offset.readout_frames(seq.cam, readout))
        shutil.copyfile(seq.root / "mav0" / "imu0" / "data.csv", tmp / "imu.csv")
    c = seq.cam.camera
    return {"frames": len(seq.cam.t_ns), "imu_samples": len(seq.imu.t_ns), "size": f"{c.width}x{c.height}",
            "bytes": sum(p.stat().st_size for p in out.iterdir() if _exported(p)),
            "command": example_command(out, seq.imu)}


def example_command(out: Path, imu, mode: str = "paper") -> list[str]:
    """The hf_example call on out with `hoverfuse run --model paper`'s filter settings for that IMU."""
    from hoverfuse.pyref.app.estimators import paper_settings
    from hoverfuse.pyref.app.fusion import RunConfig

    s = paper_settings(imu, RunConfig(model="paper", visual_mode=mode, progress=False))
    return ["hf_example", "-g", repr(s.gyro_sigma), "-a", repr(s.accel_sigma), "-h", repr(s.heading_sigma),
            "-c", str(out), "-v", mode, str(out / "imu.csv")]


def register(subparsers) -> None:
    p = subparsers.add_parser("export-c-input", help="write a sequence as hf_example's input folder "
                              "(camera.txt, PGM frames, imu.csv)",
                              description="Write a sequence as the C host example's input: DIR/camera.txt, "
                              "DIR/data.csv with a PGM per frame (or --raw: one frames.raw) and DIR/imu.csv, "
                              "for `hf_example -c DIR DIR/imu.csv` (firmware_c/examples/hf_example.c).")
    p.add_argument("sequence", metavar="SEQ", help="ASL/EuRoC folder (from simulate, or convert for a bag)")
    p.add_argument("out", metavar="DIR", help="folder to create")
    p.add_argument("--raw", action="store_true", help="the frames in one frames.raw instead of PGM files")
    output_folder.add_overwrite_argument(p, "export-c-input")
    p.set_defaults(func=_main)


def _main(args) -> int:
    report = export(args.sequence, args.out, raw=args.raw, overwrite=args.overwrite)
    print(f"{report['frames']} frames ({report['size']}), {report['imu_samples']} IMU samples -> {args.out} "
          f"({report['bytes'] / 1e6:.1f} MB)")
    print("run it (the filter settings of `hoverfuse run --model paper`; -v improved for the other mode):")
    print("  firmware_c/build/float/" + " ".join(report["command"]))
    return 0
