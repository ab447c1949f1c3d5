"""`hoverfuse evaluate`'s consistency figures on errors known by construction, and estimates.csv's σ and ρ
columns against the filter's own covariance.

The constructed case: a moving ground truth q_gt, an estimator whose world yaw is 1.2 rad off (the
evaluation aligns the initial yaw and must undo it), and errors δ drawn from a known correlated covariance
C_k (scaled per sample) with q_true = exp(δ) ⊗ q_est. The coverage and the mean NEES must be the direct
computations on those δ's."""
import numpy as np
import pytest

from hoverfuse.pyref.app import c_steppers, estimators, outputs
from hoverfuse.pyref.app.steppers import CallStepper
from hoverfuse.pyref.evaluation import consistency
from hoverfuse.pyref.evaluation import metrics as m
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings, rotation
from hoverfuse.pyref.reference.ekf import Ekf, EkfSettings

T0 = 1_403_636_579_000_000_000
DT_NS = 5_000_000  # 200 Hz
WORLD_YAW = 1.2  # the estimator's world yaw reference against the ground truth's
SIGMA0 = np.array([0.01, 0.015, 0.03])
RHO0 = np.array([[1.0, 0.6, -0.4], [0.6, 1.0, 0.3], [-0.4, 0.3, 1.0]])


def exp_q(v):
    """exp of rotation vectors (k×3) as unit quaternions (k×4), by the closed form."""
    angle = np.linalg.norm(v, axis=1)
    axis = v / np.where(angle > 0, angle, 1.0)[:, None]
    return np.column_stack([np.cos(angle / 2), np.sin(angle / 2)[:, None] * axis])


def _axis_q(axis, angle):
    q = np.zeros((len(angle), 4))
    q[:, 0], q[:, axis] = np.cos(angle / 2), np.sin(angle / 2)
    return q


def constructed(seed=5, seconds=30.0):
    """(t_ns, q_gt, q_est, σ, ρ, δ, C): q_z(WORLD_YAW) ⊗ q_gt = exp(δ) ⊗ q_est, δ_k ~ N(0, C_k)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * 1e9 / DT_NS) + 1
    t = np.arange(n) * DT_NS * 1e-9
    q_gt = m.quat_mul(m.quat_mul(_axis_q(3, 0.2 + 0.4 * t), _axis_q(2, 0.08 * np.cos(0.3 * t))),
                      _axis_q(1, 0.1 * np.sin(0.5 * t)))
    scale = 1.0 + 0.5 * np.sin(0.2 * t)  # the filter's σ changes along the run
    C0 = SIGMA0[:, None] * RHO0 * SIGMA0[None, :]
    C = scale[:, None, None] ** 2 * C0
    delta = scale[:, None] * (rng.standard_normal((n, 3)) @ np.linalg.cholesky(C0).T)
    delta[:4] = 0.0  # the yaw alignment uses the first (finite) sample: keep it exact
    q_true = m.quat_mul(m.quat_from_yaw(np.full(n, WORLD_YAW)), q_gt)
    q_est = m.quat_mul(exp_q(-delta), q_true)
    sigma = scale[:, None] * SIGMA0
    rho = np.tile([RHO0[0, 1], RHO0[0, 2], RHO0[1, 2]], (n, 1))
    return T0 + DT_NS * np.arange(n), q_gt, q_est, sigma, rho, delta, C


def direct(t_ns, sigma, delta, C, warmup_s=consistency.WARMUP_S):
    late = (t_ns - t_ns[0]) * 1e-9 >= warmup_s
    d, s = delta[late], sigma[late]
    full = [float(x @ np.linalg.inv(Ck) @ x) for x, Ck in zip(d, C[late])]
    return {"inside": (np.abs(d) <= 3.0 * s).mean(axis=0), "full": np.mean(full),
            "diagonal": np.mean(np.sum((d / s) ** 2, axis=1)), "samples": int(late.sum())}


def test_coverage_and_full_nees_are_the_direct_computations_with_the_yaw_alignment():
    t_ns, q_gt, q_est, sigma, rho, delta, C = constructed()
    # the q_est are in the estimator's world frame: their yaw differs from q_gt's by WORLD_YAW
    assert m.euler_from_quat(q_est[:1])[0, 2] - m.euler_from_quat(q_gt[:1])[0, 2] == pytest.approx(WORLD_YAW)
    got = consistency.attitude_consistency(t_ns, q_est, sigma, t_ns, q_gt, rho)
    want = direct(t_ns, sigma, delta, C)
    assert got["samples"] == want["samples"] == 4001  # 30 s at 200 Hz less the 10 s warm-up
    assert got["inside_3sigma"] == list(want["inside"])
    assert min(want["inside"]) < 1.0  # some samples outside: the fraction is not trivially 1
    assert got["nees"] == "full"
    assert got["mean_nees_full"] == pytest.approx(want["full"], rel=1e-9)
    assert got["mean_nees_diagonal"] == pytest.approx(want["diagonal"], rel=1e-9)
    assert abs(want["full"] - 3.0) < 0.2  # the δ's are as C says (the diagonal form's mean is tr ρ = 3 too)
    # ρ is used, in its column order: against swapped or sign-flipped correlations the same δ's are
    # inconsistent (expected NEES tr(ρ'⁻¹ρ) = 3.44 and 5.95), and each is its direct computation again
    for wrong in (rho[:, ::-1], -rho):
        bad = consistency.attitude_consistency(t_ns, q_est, sigma, t_ns, q_gt, wrong)["mean_nees_full"]
        C_wrong = consistency.covariance(sigma, wrong)
        assert bad == pytest.approx(direct(t_ns, sigma, delta, C_wrong)["full"], rel=1e-9)
        assert bad > want["full"] + 0.3


def test_an_overconfident_filter_has_a_large_nees_and_low_coverage():
    t_ns, q_gt, q_est, sigma, rho, delta, C = constructed(seed=6)
    got = consistency.attitude_consistency(t_ns, q_est, sigma / 2, t_ns, q_gt, rho)  # σ half the truth
    want = direct(t_ns, sigma / 2, delta, C / 4)
    assert got["inside_3sigma"] == list(want["inside"]) and max(want["inside"]) < 0.95
    assert got["mean_nees_full"] == pytest.approx(want["full"], rel=1e-9)


def _write_estimates(path, t_ns, q, sigma, rho):
    names = ["q0", "q1", "q2", "q3", *consistency.SIGMA] + ([*consistency.RHO] if rho is not None else [])
    cols = [q, sigma] + ([rho] if rho is not None else [])
    with open(path, "w") as fh:
        fh.write(",".join(["#timestamp [ns]", *names]) + "\n")
        for t, row in zip(t_ns, np.hstack(cols)):
            fh.write(f"{t}," + ",".join(repr(float(v)) for v in row) + "\n")


def test_evaluate_reads_rho_and_falls_back_to_the_diagonal_nees_without_it(tmp_path):
    t_ns, q_gt, q_est, sigma, rho, delta, C = constructed(seconds=14.0)
    want = direct(t_ns, sigma, delta, C)
    rho[:3] = np.nan  # before the filter's init: NaN rows are left out like NaN σ
    (tmp_path / "new").mkdir()
    (tmp_path / "old").mkdir()
    _write_estimates(tmp_path / "new" / "estimates.csv", t_ns, q_est, sigma, rho)
    _write_estimates(tmp_path / "old" / "estimates.csv", t_ns, q_est, sigma, None)  # before the rho columns
    new = consistency.evaluate(tmp_path / "new", tmp_path, t_ns, q_gt)["fused"]["attitude"]
    old = consistency.evaluate(tmp_path / "old", tmp_path, t_ns, q_gt)["fused"]["attitude"]
    want_new = direct(t_ns[3:], sigma[3:], delta[3:], C[3:])  # the evaluation starts at the first finite row
    assert new["mean_nees_full"] == pytest.approx(want_new["full"], rel=1e-9)
    assert new["samples"] == want_new["samples"] and old["samples"] == want["samples"]
    assert old["mean_nees_full"] is None and old["nees"] == "diagonal"
    assert old["mean_nees_diagonal"] == pytest.approx(want["diagonal"], rel=1e-9)
    md = "\n".join(consistency.markdown({"fused": {"attitude": old}}))
    assert f"{want['diagonal']:.2f}*" in md and "diagonal NEES only" in md
    assert "no rho columns" in consistency.summary_line("fused", old)
    md = "\n".join(consistency.markdown({"fused": {"attitude": new}}))
    assert f"| {new['mean_nees_full']:.2f} | {new['mean_nees_diagonal']:.2f} |" in md and "only" not in md


def _imu(n, rng):
    """A rotating body's gyro (with a bias) and accelerometer, and its true attitudes."""
    dt = DT_NS * 1e-9
    w = np.column_stack([0.4 * np.sin(np.arange(n) * 0.02), 0.3 * np.cos(np.arange(n) * 0.015), np.full(n, 0.5)])
    q = np.empty((n, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, n):
        q[k] = m.quat_mul(q[k - 1], exp_q(w[k:k + 1] * dt)[0])
    acc = np.array([rotation(qk).T @ [0.0, 0.0, 9.81] for qk in q]) + rng.normal(0, 0.05, (n, 3))
    return w + [0.01, -0.005, 0.004] + rng.normal(0, 2e-3, (n, 3)), acc, q


def _filter(model, backend="c", precision="float"):
    if model == "paper":
        from hoverfuse.firmware_c.binding import CEkf
        return Ekf(EkfSettings().validate()) if backend == "python" else CEkf(EkfSettings().validate(), precision)
    return estimators.make_filter(model, BiasEkfSettings(accel_bias=model == "bias-accel").validate(), backend, precision)


def _drive(steps, gyro, q_true, each=None):
    """init at sample 2, then predict, accelerometer, a heading every 10th sample, record."""
    assert steps.init(2, 0.0) == 0
    for k in range(3, len(gyro)):
        steps.predict(k, DT_NS * 1e-9)
        steps.update_accel(k)
        if k % 10 == 0:  # a heading, so that the yaw block is updated too
            steps.update_heading(k, float(m.euler_from_quat(q_true[k:k + 1])[0, 2]), None)
        steps.record(k)
        if each is not None:
            each(k)
    names = list(outputs.EXTRA_COLUMNS)
    return steps.columns()["extra"][:, [names.index(c) for c in (*consistency.SIGMA, *consistency.RHO)]]


def _expected(f, model):
    """σ and ρ of δ from the filter's own covariance (read from its struct, not the stepper's copy)."""
    # paper: δ = 2 δ_Σ; the gyro-bias model adds the tilt an unestimated b_a leaves (attitude_covariance)
    C = f.Sigma * 4.0 if model == "paper" else f.impl.attitude_covariance()
    s = np.sqrt(np.diag(C))
    return s, np.array([C[0, 1] / (s[0] * s[1]), C[0, 2] / (s[0] * s[2]), C[1, 2] / (s[1] * s[2])])


@pytest.mark.parametrize("model", ["bias-accel", "bias", "paper"])
def test_sigma_and_rho_columns_are_the_filters_world_frame_covariance(model):
    gyro, acc, q_true = _imu(400, np.random.default_rng(8))
    f = _filter(model)
    steps = c_steppers.CStepper(f, gyro, acc) if model == "paper" else c_steppers.CBiasStepper(f, gyro, acc)
    want = np.full((len(gyro), 6), np.nan)

    def expected(k):
        want[k] = np.concatenate(_expected(f, model))
    got = _drive(steps, gyro, q_true, expected)
    assert np.isnan(got[:3]).all()  # not recorded before the init: NaN like the other columns
    np.testing.assert_allclose(got[3:], want[3:], rtol=1e-12, atol=0)
    assert np.abs(want[3:, 3:]).max() > 0.01  # the rotation correlates the axes: ρ is not trivially 0
    assert np.all(np.abs(want[3:, 3:]) < 1)


@pytest.mark.parametrize("model", ["bias-accel", "paper"])
def test_the_python_backend_gives_the_c_doubles_sigma_and_rho(model):
    gyro, acc, q_true = _imu(400, np.random.default_rng(9))
    f_c = _filter(model, "c", "double")
    fast = c_steppers.CStepper(f_c, gyro, acc) if model == "paper" else c_steppers.CBiasStepper(f_c, gyro, acc)
    c = _drive(fast, gyro, q_true)
    py = _drive(CallStepper(_filter(model, "python"), gyro, acc), gyro, q_true)
    assert np.isnan(py[:3]).all() and np.isfinite(py[3:]).all()
    np.testing.assert_allclose(py[3:], c[3:], rtol=0, atol=3 * 20 * 2.2e-16)  # 3√n·ε, n = 400: measured 0.49√n·ε


def test_rows_without_a_covariance_are_left_out_not_an_error():
    """A float P can round an attitude block to singular (|ρ| = 1) or a σ to 0: such a row has no NEES, so
    it is left out of every figure (as a NaN row is), and the rest are the direct computations."""
    t_ns, q_gt, q_est, sigma, rho, delta, C = constructed(seconds=12.0)
    sigma, rho = sigma.copy(), rho.copy()
    late = np.flatnonzero((t_ns - t_ns[0]) * 1e-9 >= consistency.WARMUP_S)
    rho[late[3], 0], sigma[late[7], 2] = 1.0, 0.0
    got = consistency.attitude_consistency(t_ns, q_est, sigma, t_ns, q_gt, rho)
    keep = np.ones(len(t_ns), bool)
    keep[[late[3], late[7]]] = False
    want = direct(t_ns[keep], sigma[keep], delta[keep], C[keep], warmup_s=consistency.WARMUP_S)
    assert got["samples"] == want["samples"] == len(late) - 2
    assert got["mean_nees_full"] == pytest.approx(want["full"], rel=1e-9)
