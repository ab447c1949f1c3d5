"""What the bias kernels' generator changes only in form: the list schedule of each body
(codegen/schedule.py) computes what CasADi's order computes, bit for bit, and the 9-state accel update's
factored sequential form (model/bias_ekf.py) equals ekf_update_sequential's gain form."""
import math
import re

import casadi as ca
import numpy as np
import pytest

from hoverfuse.codegen import generate as g
from hoverfuse.codegen import generate_bias
from hoverfuse.model import bias_ekf
from hoverfuse.model.ekf import ekf_update_sequential, symmetric_from_upper, upper

_SIGNATURE = re.compile(r"CASADI_SYMBOL_EXPORT void (\w+)\(([^)]*)\) \{\n(.*?)\n\}\n", re.S)


def _bodies(reorder):
    models = [k for m in bias_ekf.MODELS for k in bias_ekf.bias_kernels(m)]
    kernels = [generate_bias._ordered(k, "hfk_") for k in models]
    code = g.emit(kernels, [k.name_out() for k in models], "double", "hfk_", "k", "", "K_H",
                  reorder=reorder)["k.c"]
    return {m.group(1): (m.group(2), m.group(3)) for m in _SIGNATURE.finditer(code)}


def _run(params, body, rng):
    """The body's assignments as Python (IEEE double, one rounding per operation as in C)."""
    env = {"casadi_sq": lambda v: v * v, "sqrt": lambda v: math.sqrt(abs(v))}
    for p in params.split(","):
        name = p.split()[-1].lstrip("*")
        env[name] = list(rng.uniform(0.5, 1.5, 64)) if "*" in p else float(rng.uniform(0.5, 1.5))
    for line in body.splitlines():
        if "=" in line and not line.lstrip().startswith("casadi_real"):
            exec(line.strip().rstrip(";").replace("1./", "1.0/"), env)
    return {k: v for k, v in env.items() if isinstance(v, list)}


def test_scheduled_bodies_compute_casadis_order_bit_for_bit():
    casadi_order, scheduled = _bodies(False), _bodies(True)
    assert casadi_order.keys() == scheduled.keys() and len(scheduled) == 14
    moved = 0
    for name, (params, body) in scheduled.items():
        moved += body != casadi_order[name][1]
        for seed in range(3):
            a = _run(casadi_order[name][0], casadi_order[name][1], np.random.default_rng(seed))
            b = _run(params, body, np.random.default_rng(seed))
            assert a == b, name  # every output array, every word
    assert moved >= 2  # at least the two accel kernels are reordered


@pytest.mark.parametrize("consider", [False, True])
def test_factored_sequential_update_equals_the_gain_form(consider):
    n, m = 9, 3
    rng = np.random.default_rng(3)
    A = rng.normal(size=(n, n))
    P_num = A @ A.T + n * np.eye(n)
    H_num, y_num = rng.normal(size=(m, n)), rng.normal(size=m)
    w = np.zeros(n)
    w[3:6] = rng.normal(size=3)
    w /= np.linalg.norm(w)
    p, H, y = ca.SX.sym("p", n * (n + 1) // 2), ca.SX.sym("H", m, n), ca.SX.sym("y", m)
    P = symmetric_from_upper(p, n)
    cw = ca.DM(w) if consider else None
    outs = []
    for update in (ekf_update_sequential, bias_ekf.update_sequential_factored):
        delta, P_new, S, nis = update(P, y, H, 0.04, cw)
        f = ca.Function("u", [p, H, y], [delta, upper(P_new), upper(S), nis])
        outs.append([np.asarray(v).ravel() for v in f(P_num[np.triu_indices(n)], H_num, y_num)])
    for gain_form, factored in zip(*outs):
        assert np.allclose(factored, gain_form, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("body", ["  casadi_real a0;\n  a0=x[0];\n  if (a0) a0=1.;\n  y[0]=a0;",
                                  "  casadi_real a0;\n  a0=x[0];\n  y[1]=0.;\n  y[0]=a0;"],
                         ids=["a non-assignment line", "a constant store"])
def test_schedule_refuses_what_it_would_drop(body):
    from hoverfuse.codegen.schedule import schedule
    assert schedule("  casadi_real a0;\n  a0=x[0];\n  y[0]=(a0*a0);") != ""  # a plain body is accepted
    with pytest.raises(ValueError, match="schedule"):
        schedule(body)
