"""The bias-aware C filter (hf_bias.c) from Python through ctypes, prebuilt or built on first use like
binding.build (shared_library.py)."""
from __future__ import annotations

import ctypes
import dataclasses
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c import libraries, manifest  # noqa: F401 (manifest: the lists libraries.bias reads)
from hoverfuse.firmware_c.shared_library import build_shared_library

HERE = Path(__file__).resolve().parent
MODELS = {"g": 0, "ga": 1}
SETTINGS_FIELDS = (
    "gyro_noise_density", "gyro_random_walk", "gyro_bias_sigma", "accel_random_walk", "accel_bias_sigma",
    "accel_sigma", "accel_tau", "dynamic_sigma", "dynamic_threshold", "heading_sigma", "rest_tau",
    "rest_gyro_threshold", "rest_accel_threshold", "rest_time", "rest_sigma", "gravity",
    "initial_tilt_sigma", "initial_yaw_sigma", "dt_max", "gyro_max", "accel_max",
    "accel_innovation_gate", "heading_innovation_gate", "spread_tau", "level_time", "accel_bias_yaw_rate",
)
STATE_LEN = 13 + 45


def build(precision: str = "float", extra_cflags=(), out_dir: Path | None = None) -> Path:
    """common/ and bias/ sources.mk (the runtime, then the kernels of bias/generated/<precision>) as a shared
    library: the wheel's prebuilt one when its key matches, else shared_library.py's cache."""
    return build_shared_library(*libraries.bias(precision, extra_cflags), out_dir)


def _structs(real):
    class Settings(ctypes.Structure):
        _fields_ = [("model", ctypes.c_int32)] + [(n, real) for n in SETTINGS_FIELDS]

    class Constants(ctypes.Structure):
        _fields_ = [("noise", real * 4)] + [(n, real) for n in ("gyro_density2", "rest_var", "rest_gyro2",
                                                                 "rest_accel2", "accel_var", "dynamic_weight",
                                                                 "dynamic2_threshold")]

    class State(ctypes.Structure):
        _fields_ = [("q", real * 4), ("gyro_bias", real * 3), ("gravity_lp", real * 3),
                    ("accel_bias", real * 3), ("P", real * 45)]

    class Rest(ctypes.Structure):
        _fields_ = [("gyro_lp", real * 3), ("accel_lp", real * 3), ("still_time", real),
                    ("at_rest", ctypes.c_uint32)]

    class Counters(ctypes.Structure):
        _fields_ = [("dynamic", ctypes.c_uint32), ("rest_updates", ctypes.c_uint32),
                    ("accel_rejected", ctypes.c_uint32), ("heading_rejected", ctypes.c_uint32)]

    class Scratch(ctypes.Structure):
        _fields_ = [("x", State), ("spare", State), ("d", real * 10), ("dynamic2", real), ("detector", Rest),
                    ("par", real * 4), ("spread2", real), ("accel_prev", real * 3), ("gyro_spread2", real),
                    ("yaw_excitation", real), ("accel_bias_learning", ctypes.c_uint32)]

    class Bias(ctypes.Structure):
        _fields_ = [("settings", Settings), ("constants", Constants), ("state", State), ("rest", Rest),
                    ("accel", real * 10),
                    ("heading", real * 6), ("last_dt", real), ("dynamic2", real), ("spread2", real),
                    ("accel_prev", real * 3), ("gyro_spread2", real), ("gyro_prev", real * 3),
                    ("gyro_prev2", real * 3), ("gyro_count", ctypes.c_uint32),
                    ("level_elapsed", real), ("level_sum2", real), ("level_count", ctypes.c_uint32),
                    ("yaw_excitation", real), ("accel_bias_learning", ctypes.c_uint32), ("flags", ctypes.c_uint32),
                    ("counters", Counters), ("scratch", Scratch)]
    return Settings, State, Bias


class CBiasLibrary:
    def __init__(self, precision: str = "float", **build_kw):
        self.precision = precision
        self.real = ctypes.c_float if precision == "float" else ctypes.c_double
        self.dtype = np.float32 if precision == "float" else np.float64
        self.path = build(precision, **build_kw)
        self.lib = ctypes.CDLL(str(self.path))
        self.Settings, self.State, self.Bias = _structs(self.real)
        self.Counters = dict(self.Bias._fields_)["counters"]
        r = self.real
        P = ctypes.POINTER
        L = self.lib
        sig = {
            "hf_bias_setup": [P(self.Bias), P(self.Settings)],
            "hf_bias_init": [P(self.Bias), P(r), r], "hf_bias_restart": [P(self.Bias), P(r), r],
            "hf_bias_predict": [P(self.Bias), P(r), r], "hf_bias_update_accel": [P(self.Bias), P(r)],
            "hf_bias_update_heading": [P(self.Bias), r], "hf_bias_update_heading_sigma": [P(self.Bias), r, r],
            "hf_bias_run_batch": [P(self.Bias), ctypes.c_size_t, P(r), P(r), P(r), P(r), P(r), P(r),
                                  P(ctypes.c_uint8)],
            "hf_bias_get_state": [P(self.Bias), P(self.State)], "hf_bias_set_state": [P(self.Bias), P(self.State)],
            "hf_bias_get_gyro_bias": [P(self.Bias), P(r)], "hf_bias_get_accel_bias": [P(self.Bias), P(r)],
            "hf_bias_get_attitude_sigma": [P(self.Bias), P(r)], "hf_bias_get_quaternion": [P(self.Bias), P(r)],
            "hf_bias_get_euler": [P(self.Bias), P(r)],
            "hf_bias_get_rest": [P(self.Bias), P(ctypes.c_uint32)],
            "hf_bias_get_accel_bias_learning": [P(self.Bias), P(ctypes.c_uint32)],
            "hf_bias_get_counters": [P(self.Bias), P(self.Counters)],
            "hf_bias_get_flags": [P(self.Bias), P(ctypes.c_uint32)],
            "hf_bias_get_accel_innovation": [P(self.Bias), P(r)],
        }
        for name, args in sig.items():
            getattr(L, name).argtypes = args
            getattr(L, name).restype = ctypes.c_int
        self.default_settings = self.Settings.in_dll(L, "hf_bias_default_settings")


class CBias:
    """The C bias filter with the calls of pyref's BiasEkf (settings: a BiasEkfSettings or keywords)."""

    def __init__(self, settings=None, library: CBiasLibrary | None = None, **overrides):
        self.L = library or CBiasLibrary("float")
        values = dataclasses.asdict(settings) if settings is not None else {}
        values.update(overrides)
        s = self.L.Settings()
        ctypes.pointer(s)[0] = self.L.default_settings
        for k, v in values.items():
            if k == "accel_bias":
                s.model = MODELS["ga" if v else "g"]
            else:
                setattr(s, k, v)
        self.n = 9 if s.model == 1 else 6
        self.f = self.L.Bias()
        st = self.L.lib.hf_bias_setup(ctypes.byref(self.f), ctypes.byref(s))
        if st != 0:
            raise ValueError(f"hf_bias_setup refused the settings (status {st})")

    def _vec(self, x, n=3):
        a = np.ascontiguousarray(x, dtype=self.L.dtype)
        assert a.shape == (n,)
        return a.ctypes.data_as(ctypes.POINTER(self.L.real)), a

    def init(self, acc, yaw=0.0):
        p, _keep = self._vec(acc)
        return self.L.lib.hf_bias_init(ctypes.byref(self.f), p, yaw)

    def restart(self, acc, yaw=0.0):
        p, _keep = self._vec(acc)
        return self.L.lib.hf_bias_restart(ctypes.byref(self.f), p, yaw)

    def predict(self, gyro, dt):
        p, _keep = self._vec(gyro)
        return self.L.lib.hf_bias_predict(ctypes.byref(self.f), p, dt)

    def update_accel(self, acc):
        p, _keep = self._vec(acc)
        return self.L.lib.hf_bias_update_accel(ctypes.byref(self.f), p)

    def update_heading(self, yaw, sigma=None):
        if sigma is None:
            return self.L.lib.hf_bias_update_heading(ctypes.byref(self.f), yaw)
        return self.L.lib.hf_bias_update_heading_sigma(ctypes.byref(self.f), yaw, sigma)

    def run_batch(self, gyro, acc, dt, yaw=None, with_state=False):
        """Returns (q (n×4), status (n), states (n×58) or None)."""
        n = len(gyro)
        dt_ = self.L.dtype
        g = np.ascontiguousarray(gyro, dtype=dt_)
        a = np.ascontiguousarray(acc, dtype=dt_)
        d = np.ascontiguousarray(dt, dtype=dt_)
        y = None if yaw is None else np.ascontiguousarray(yaw, dtype=dt_)
        q = np.empty((n, 4), dtype=dt_)
        states = np.empty((n, STATE_LEN), dtype=dt_) if with_state else None
        status = np.empty(n, dtype=np.uint8)
        R = ctypes.POINTER(self.L.real)

        def ptr(x):
            return None if x is None else x.ctypes.data_as(R)
        self.L.lib.hf_bias_run_batch(ctypes.byref(self.f), n, ptr(g), ptr(a), ptr(d), ptr(y), ptr(q), ptr(states),
                                     status.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)))
        return q, status, states

    # --- state
    @property
    def q(self):
        return np.array(self.f.state.q[:], dtype=float)

    @property
    def bg(self):
        return np.array(self.f.state.gyro_bias[:], dtype=float)

    @property
    def ba(self):
        return np.array(self.f.state.accel_bias[:], dtype=float) if self.n == 9 else None

    @property
    def v(self):
        return np.array(self.f.state.gravity_lp[:], dtype=float)

    @property
    def P(self):
        return unpack_state_P(np.array(self.f.state.P[:], dtype=float), self.n)

    @property
    def rest(self) -> bool:
        return bool(self.f.rest.at_rest)

    @property
    def flags(self) -> int:
        return int(self.f.flags)

    @property
    def counters(self) -> dict:
        c = self.f.counters
        return {"dynamic": c.dynamic, "rest_updates": c.rest_updates, "accel_rejected": c.accel_rejected,
                "heading_rejected": c.heading_rejected}

    def attitude_covariance(self):
        """pyref's attitude_covariance() from the C state's P and the settings (the C getter of σ adds the same
        floor: tests/c/bias/test_bias_getters.py)."""
        return self.P[0:3, 0:3] + self.attitude_floor()

    def attitude_floor(self):
        """The gyro-bias model's (σ_ba/g)² on x and y that the C's σ getter adds (0 with b_a estimated)."""
        s = self.f.settings
        floor = 0.0 if self.n == 9 else (float(s.accel_bias_sigma) / float(s.gravity)) ** 2
        return np.diag([floor, floor, 0.0])

    def sigma(self):
        """pyref's sigma(): the C getter's values in float64."""
        return self.get_attitude_sigma().astype(float)

    # --- the C getters (the properties above read the struct)
    def _get(self, name, out):
        arg = out if isinstance(out, ctypes.Array) else ctypes.byref(out)  # an array passes as its first word
        assert getattr(self.L.lib, name)(ctypes.byref(self.f), arg) == 0, name
        return out

    def get_gyro_bias(self):
        return np.array(self._get("hf_bias_get_gyro_bias", (self.L.real * 3)())[:], dtype=self.L.dtype)

    def get_accel_bias(self):
        return np.array(self._get("hf_bias_get_accel_bias", (self.L.real * 3)())[:], dtype=self.L.dtype)

    def get_euler(self):
        """roll, pitch, yaw (Z-Y-X, rad) from hf_bias_get_euler."""
        return np.array(self._get("hf_bias_get_euler", (self.L.real * 3)())[:], dtype=self.L.dtype)

    def get_attitude_sigma(self):
        return np.array(self._get("hf_bias_get_attitude_sigma", (self.L.real * 3)())[:], dtype=self.L.dtype)

    def get_levelling(self) -> int:
        return int(self._get("hf_bias_get_levelling", ctypes.c_uint32()).value)

    def get_rest(self) -> int:
        return int(self._get("hf_bias_get_rest", ctypes.c_uint32()).value)

    def get_accel_bias_learning(self) -> int:
        """Bit i: the last accel update learnt b_a axis i (hf_bias_get_accel_bias_learning)."""
        return int(self._get("hf_bias_get_accel_bias_learning", ctypes.c_uint32()).value)

    def get_flags(self) -> int:
        return int(self._get("hf_bias_get_flags", ctypes.c_uint32()).value)

    def get_counters(self) -> dict:
        c = self._get("hf_bias_get_counters", self.L.Counters())
        return {k: int(getattr(c, k)) for k, _ in c._fields_}

    def get_accel_innovation(self):
        """(y, S upper, nis) of the last accel update: 10 words."""
        return np.array(self._get("hf_bias_get_accel_innovation", (self.L.real * 10)())[:], dtype=self.L.dtype)

    def get_state(self):
        st = self.L.State()
        assert self.L.lib.hf_bias_get_state(ctypes.byref(self.f), ctypes.byref(st)) == 0
        return st

    def set_state(self, st) -> int:
        """hf_bias_set_state with a saved state (any library's State, or its bytes)."""
        own = self.L.State.from_buffer_copy(bytes(st))
        return self.L.lib.hf_bias_set_state(ctypes.byref(self.f), ctypes.byref(own))

    def raw(self) -> bytes:
        return ctypes.string_at(ctypes.addressof(self.f), ctypes.sizeof(self.f))


def unpack_state_P(p45, n):
    """The n×n symmetric P from the state's upper-triangle storage (its first n(n+1)/2 entries)."""
    P = np.zeros((n, n))
    P[np.triu_indices(n)] = p45[: n * (n + 1) // 2]
    return np.triu(P) + np.triu(P, 1).T


def state_vector(states, n):
    """Split run_batch's states (k×58) into q, b_g, v, b_a and P (k×n×n)."""
    states = np.asarray(states, dtype=float)
    P = np.zeros((len(states), n, n))
    iu = np.triu_indices(n)
    P[:, iu[0], iu[1]] = states[:, 13:13 + n * (n + 1) // 2]
    P = P + np.triu(P, 1).transpose(0, 2, 1)
    return states[:, 0:4], states[:, 4:7], states[:, 7:10], states[:, 10:13], P
