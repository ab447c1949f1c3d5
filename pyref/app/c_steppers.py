"""The fast steppers of the C filters: CallStepper's calls, in the same order on the same values, by address.

:class:`AddressStepper` holds what both C filters share: the library loaded again as a ``PyDLL`` with our
own prototypes taking raw addresses, the samples converted once to the build's precision (the same
rounding as the bindings' per-call conversion), arrays allocated once with their addresses noted, and the
predict / accelerometer / heading sequence. A sample then costs a handful of ctypes calls and no Python
arrays. ``PyDLL`` keeps the GIL: these calls take microseconds, and releasing it for each (as ``CDLL``
does) would hand it to the frame-decoding threads, and the main thread would then wait for it back, up to
a switch interval (5 ms) per call.

- :class:`CStepper`: the paper's 4-state filter (``CEkf``, hf_ekf.h); its getters give q, Euler angles, P
  and Σ per sample.
- :class:`CBiasStepper`: the bias-aware filter (``estimators.BiasFilter`` on ``CBias``, hf_bias.h); it copies the
  raw state per sample and derives euler, the 4×4 P's diagonal and the extra columns for all samples at
  once in ``columns``, with the same numpy operations that ``BiasFilter`` and ``outputs.extra_columns``
  apply to one sample.

Each gives CallStepper's record, byte for byte (tests/app/test_app_fast_paths.py).
"""
from __future__ import annotations

import ctypes

import numpy as np

from hoverfuse.firmware_c.bias_binding import state_vector
from hoverfuse.pyref.app import outputs
from hoverfuse.pyref.app.steppers import INNOVATION_KEPT, CallStepper
from hoverfuse.pyref.reference import quaternion as quat
from hoverfuse.pyref.reference.bias_ekf import quat_mul

VP = ctypes.c_void_p


class AddressStepper(CallStepper):
    """CallStepper's per-sample calls on a C filter by address; a subclass keeps innovations and the record.

    calls: the C names of (predict, update_accel, update_heading, update_heading_sigma); prototypes:
    (name, restype, argtypes) of every function the subclass uses, these four included.
    """

    def __init__(self, f, gyro, acc, path, real, handle: int, calls, prototypes):
        super().__init__(f, gyro, acc)
        self._n, self._dtype = len(gyro), np.float32 if real is ctypes.c_float else np.float64
        self._size = np.dtype(self._dtype).itemsize
        self._base = {}  # array addresses once: numpy's .ctypes attribute costs a microsecond per use
        self._gyro = self._keep(np.ascontiguousarray(gyro, self._dtype))
        self._acc = self._keep(np.ascontiguousarray(acc, self._dtype))
        lib = ctypes.PyDLL(str(path))  # the same loaded library; our own prototypes, GIL kept
        self._fn = {}
        for name, restype, args in prototypes:
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, list(args)
            self._fn[name] = fn
        self._predict, self._accel, self._heading, self._heading_sigma = (self._fn[name] for name in calls)
        self._handle = handle

    def _keep(self, a: np.ndarray) -> np.ndarray:
        self._base[id(a)] = a.ctypes.data
        return a

    def _array(self, width: int) -> np.ndarray:
        """n rows of width values of the build's precision, NaN until a call writes them."""
        return self._keep(np.full((self._n, width), np.nan, self._dtype))

    def _row(self, a: np.ndarray, k: int) -> int:
        return self._base[id(a)] + k * a.strides[0]

    def predict(self, k: int, dt: float) -> int:
        return self._predict(self._handle, self._row(self._gyro, k), dt)

    def update_accel(self, k: int) -> int:
        status = self._accel(self._handle, self._row(self._acc, k))
        if status in INNOVATION_KEPT:
            self._keep_accel(k)
        return status

    def update_heading(self, k: int, yaw: float, sigma: float | None) -> int:
        if sigma is None:
            status = self._heading(self._handle, yaw)
        else:
            status = self._heading_sigma(self._handle, yaw, sigma)
        if status in INNOVATION_KEPT:
            self._keep_heading(k)
        return status

    def _keep_accel(self, k: int) -> None:
        raise NotImplementedError

    def _keep_heading(self, k: int) -> None:
        raise NotImplementedError


class CStepper(AddressStepper):
    """The paper's filter (``CEkf``) by address: q, Euler angles, P and Σ from its getters per sample."""

    def __init__(self, f, gyro: np.ndarray, acc: np.ndarray):
        real = f.c.real
        prototypes = (("hf_ekf_predict", ctypes.c_int, (VP, VP, real)), ("hf_ekf_update_accel", ctypes.c_int, (VP, VP)),
                      ("hf_ekf_update_heading", ctypes.c_int, (VP, real)),
                      ("hf_ekf_update_heading_sigma", ctypes.c_int, (VP, real, real)),
                      ("hf_ekf_get_quaternion", None, (VP, VP)), ("hf_ekf_get_euler", None, (VP, VP)),
                      ("hf_ekf_get_covariance", ctypes.c_int, (VP, VP)),
                      ("hf_ekf_get_error_covariance", ctypes.c_int, (VP, VP)),
                      ("hf_ekf_get_accel_innovation", None, (VP, VP, VP, VP)),
                      ("hf_ekf_get_heading_innovation", None, (VP, VP, VP, VP)))
        calls = ("hf_ekf_predict", "hf_ekf_update_accel", "hf_ekf_update_heading", "hf_ekf_update_heading_sigma")
        super().__init__(f, gyro, acc, f.c.path, real, ctypes.addressof(f._ekf), calls, prototypes)
        self._q, self._euler, self._P, self._Sigma = self._array(4), self._array(3), self._array(16), self._array(9)
        self._innov = self._array(4)
        self._scratch = self._keep(np.zeros(8, self._dtype))  # q or Euler angles, heading innovation (y, nis)

    def _keep_accel(self, k: int) -> None:
        row = self._row(self._innov, k)
        self._fn["hf_ekf_get_accel_innovation"](self._handle, row, None, row + 3 * self._size)

    def _keep_heading(self, k: int) -> None:
        base = self._base[id(self._scratch)]
        self._fn["hf_ekf_get_heading_innovation"](self._handle, base, None, base + 2 * self._size)
        self.innov_h[k] = self._scratch[:3]

    def yaw(self) -> float:
        self._fn["hf_ekf_get_euler"](self._handle, self._base[id(self._scratch)])
        return float(self._scratch[2])

    def quaternion(self) -> np.ndarray:
        self._fn["hf_ekf_get_quaternion"](self._handle, self._base[id(self._scratch)])
        return self._scratch[:4].astype(np.float64)

    def record(self, k: int) -> None:
        fn, h = self._fn, self._handle
        fn["hf_ekf_get_quaternion"](h, self._row(self._q, k))
        fn["hf_ekf_get_euler"](h, self._row(self._euler, k))
        fn["hf_ekf_get_covariance"](h, self._row(self._P, k))
        fn["hf_ekf_get_error_covariance"](h, self._row(self._Sigma, k))

    def columns(self) -> dict[str, np.ndarray]:
        P = self._P.astype(np.float64).reshape(-1, 4, 4)
        return dict(q=self._q.astype(np.float64), euler=self._euler.astype(np.float64),
                    P_diag=np.diagonal(P, axis1=1, axis2=2).copy(), innov_a=self._innov.astype(np.float64),
                    innov_h=self.innov_h, extra=self._paper_extra())

    def _paper_extra(self) -> np.ndarray:
        """outputs.extra_columns of the 4-state filter for every sample: no biases, σ and ρ from Σ, no rest."""
        extra = np.full((len(self._Sigma), len(outputs.EXTRA_COLUMNS)), np.nan)
        extra[:, 6:9], extra[:, 10:13] = outputs.paper_sigma_rho(self._Sigma.astype(np.float64).reshape(-1, 3, 3))
        extra[:, 9] = np.where(np.isnan(self._Sigma[:, 0]), np.nan, 0.0)
        return extra


class CBiasStepper(AddressStepper):
    """The bias-aware C filter (``BiasFilter`` on ``CBias``) by address: the raw state and rest flag per
    sample, the innovations from the struct's fields (where ``BiasFilter`` reads them)."""

    def __init__(self, f, gyro: np.ndarray, acc: np.ndarray):
        L, real = f.impl.L, f.impl.L.real
        prototypes = (("hf_bias_predict", ctypes.c_int, (VP, VP, real)),
                      ("hf_bias_update_accel", ctypes.c_int, (VP, VP)),
                      ("hf_bias_update_heading", ctypes.c_int, (VP, real)),
                      ("hf_bias_update_heading_sigma", ctypes.c_int, (VP, real, real)),
                      ("hf_bias_get_state", ctypes.c_int, (VP, VP)), ("hf_bias_get_rest", ctypes.c_int, (VP, VP)),
                      ("memmove", VP, (VP, VP, ctypes.c_size_t)))  # libc's, found through the library
        calls = ("hf_bias_predict", "hf_bias_update_accel", "hf_bias_update_heading", "hf_bias_update_heading_sigma")
        handle = ctypes.addressof(f.impl.f)
        super().__init__(f, gyro, acc, L.path, real, handle, calls, prototypes)
        self._states = self._array(ctypes.sizeof(L.State) // self._size)  # HfBiasState: q, b_g, v, b_a, P
        self._rest = self._keep(np.zeros(self._n, np.uint32))
        self._accel_d, self._heading_d = self._array(len(f.impl.f.accel)), self._array(len(f.impl.f.heading))
        self._accel_at, self._heading_at = handle + L.Bias.accel.offset, handle + L.Bias.heading.offset
        self._get_state, self._get_rest, self._memmove = (self._fn[name] for name in
                                                          ("hf_bias_get_state", "hf_bias_get_rest", "memmove"))

    def _keep_accel(self, k: int) -> None:
        self._memmove(self._row(self._accel_d, k), self._accel_at, self._accel_d.strides[0])

    def _keep_heading(self, k: int) -> None:
        self._memmove(self._row(self._heading_d, k), self._heading_at, self._heading_d.strides[0])

    def record(self, k: int) -> None:
        self._get_state(self._handle, self._row(self._states, k))
        self._get_rest(self._handle, self._row(self._rest, k))

    def columns(self) -> dict[str, np.ndarray]:
        n_err = self.f.impl.n
        q, bg, _, ba, P = state_vector(self._states, n_err)  # P (n, n_err, n_err), as CBias.P of one sample
        kept = ~np.isnan(q[:, 0])  # the recorded samples (a recorded q is a valid state)
        euler, P_diag = np.full((self._n, 3), np.nan), np.full((self._n, 4), np.nan)
        euler[kept] = np.column_stack(quat.to_euler(q[kept]))
        T = _tangent_half_rows(q[kept])  # BiasFilter.P: T Σ_θθ Tᵀ, the same matrix products per sample
        P_diag[kept] = np.diagonal(T @ P[kept, 0:3, 0:3] @ T.transpose(0, 2, 1), axis1=1, axis2=2)
        extra = np.full((self._n, len(outputs.EXTRA_COLUMNS)), np.nan)
        extra[:, 0:3] = bg
        if n_err == 9:  # ba stays NaN for the gyro-bias model
            extra[:, 3:6] = ba
        extra[:, 6:9], extra[:, 10:13] = outputs.sigma_rho(P[:, 0:3, 0:3] + self.f.impl.attitude_floor())
        extra[:, 9] = np.where(kept, (self._rest != 0).astype(np.float64), np.nan)
        a, h = self._accel_d.astype(np.float64), self._heading_d.astype(np.float64)
        return dict(q=q, euler=euler, P_diag=P_diag, innov_a=a[:, [0, 1, 2, -1]], innov_h=h[:, [0, 1, -1]],
                    extra=extra)


def _tangent_half_rows(q: np.ndarray) -> np.ndarray:
    """bias_ekf.tangent_half of every row of q (k×4×3), by its very operations (so the same bits)."""
    return 0.5 * np.stack([quat_mul(e, q.T).T for e in np.eye(4)[1:]], axis=2)
