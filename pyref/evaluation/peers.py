"""Other 6D (gyro + accelerometer) orientation filters, run on the same IMU samples as ours.

Each returns body-to-world quaternions, scalar first, one per IMU sample, in a z-up world frame (their
world yaw reference differs from ours; the evaluation aligns every estimate by its initial yaw offset).
The packages are optional (the ``bench`` extra); a missing one is reported with the pip command that
installs it.

- ``vqf``: VQF (Laidig & Seel 2023), ``VQF.updateBatch``'s 6D quaternion, default parameters.
- ``imufusion``: x-io's Fusion AHRS, ``update_no_magnetometer``, default settings (gain 0.5, NWU).
- ``madgwick`` / ``mahony``: the ``ahrs`` package's Madgwick (gain 0.033) and Mahony filters, defaults.
"""
from __future__ import annotations

import importlib.util

import numpy as np

G = 9.80665


def _vqf(gyro, acc, dt):
    import vqf

    return vqf.VQF(dt).updateBatch(np.ascontiguousarray(gyro), np.ascontiguousarray(acc))["quat6D"]


def _imufusion(gyro, acc, dt):
    import imufusion

    ahrs = imufusion.Ahrs()
    ahrs.set_sample_period(dt)
    q = np.empty((len(gyro), 4))
    g_deg, a_g = np.degrees(gyro), acc / G  # its units: deg/s and g
    for k in range(len(gyro)):
        ahrs.update_no_magnetometer(g_deg[k], a_g[k])
        q[k] = ahrs.get_quaternion()
    return q


def _ahrs(name):
    def run(gyro, acc, dt):
        from ahrs import filters

        return getattr(filters, name)(gyr=gyro, acc=acc, frequency=1.0 / dt).Q
    return run


# name -> (module to import, pip requirement, runner(gyro (n,3) rad/s, acc (n,3) m/s², dt s) -> q (n,4))
PEERS = {
    "vqf": ("vqf", "vqf", _vqf),
    "imufusion": ("imufusion", "imufusion", _imufusion),
    "madgwick": ("ahrs", "ahrs", _ahrs("Madgwick")),
    "mahony": ("ahrs", "ahrs", _ahrs("Mahony")),
}


def parse(names: str | list[str] | None) -> list[str]:
    """Peer names from "a,b" or a list; ValueError naming the known ones for an unknown name."""
    if not names:
        return []
    items = names.split(",") if isinstance(names, str) else list(names)
    items = [n.strip().lower() for n in items if n.strip()]
    unknown = [n for n in items if n not in PEERS]
    if unknown:
        raise ValueError(f"unknown peer(s) {', '.join(unknown)}: known are {', '.join(PEERS)}")
    return list(dict.fromkeys(items))


def missing(name: str) -> str | None:
    """None when the peer's package imports, else the pip command that installs it."""
    module, requirement, _ = PEERS[name]
    if importlib.util.find_spec(module) is None:
        return f"pip install {requirement}  (or pip install 'hoverfuse[bench]')"
    return None


def run_peer(name: str, t_ns: np.ndarray, gyro: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """The peer's unit quaternions at t_ns. Non-finite samples are held from the previous one (the
    peers have no way to reject a sample), and the rate is the median sample interval's."""
    if len(t_ns) < 2:
        raise ValueError("a peer needs at least 2 IMU samples")
    dt = float(np.median(np.diff(t_ns))) * 1e-9
    gyro, acc = _hold_bad_rows(gyro), _hold_bad_rows(acc)
    q = np.asarray(PEERS[name][2](gyro.astype(np.float64), acc.astype(np.float64), dt), dtype=np.float64)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _hold_bad_rows(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=np.float64)
    bad = ~np.all(np.isfinite(x), axis=1)
    if bad.all():
        raise ValueError("no finite IMU sample")
    first = int(np.argmax(~bad))
    x[:first] = x[first]
    for k in np.flatnonzero(bad):
        if k > first:
            x[k] = x[k - 1]
    return x
