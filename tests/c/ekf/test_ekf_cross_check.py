"""The generated C filter against the independent Python reference, step by step.

A simulated 106.94 s hover at 200 Hz (21,388 IMU samples, the paper's size) with gyro bias, bias
random walk and noise; prediction and accelerometer update every sample, a heading update every 10th.
"""
import numpy as np
import pytest

from support.compare import assert_relative, relative_gaps
from support.ekf_runs import FLOAT_COV_TOL, FLOAT_TOL, double_cov_tol, double_tol, hover, sigma_of
from support.rounding import in_eps
from hoverfuse.codegen.generate import generate
from hoverfuse.firmware_c.binding import CEkf, CLibrary, build
from hoverfuse.model.ekf import FilterOptions
from hoverfuse.pyref.reference.ekf import NORM_VAR, Ekf, EkfSettings, error_covariance, tangent_basis

N_PAPER = 21388
SETTINGS = EkfSettings(gyro_sigma=0.02, accel_sigma=0.1, heading_sigma=0.01)  # hoverfuse run's defaults


def run_side_by_side(filters, t_ns, gyro, accel, heading, every=10):
    """Step all filters identically; return per-step (q, P, Σ) arrays of each, and all statuses."""
    n = len(t_ns)
    qs = [np.empty((n, 4)) for _ in filters]
    Ps = [np.empty((n, 4, 4)) for _ in filters]
    Ss = [np.empty((n, 3, 3)) for _ in filters]
    statuses = []
    for f in filters:
        statuses.append(int(f.init(accel[0], float(heading[0]))))
    dt = np.diff(t_ns) * 1e-9
    for k in range(n):
        for i, f in enumerate(filters):
            if k > 0:
                statuses.append(int(f.predict(gyro[k], float(dt[k - 1]))))
                statuses.append(int(f.update_accel(accel[k])))
                if k % every == 0:
                    statuses.append(int(f.update_heading(float(heading[k]))))
            qs[i][k] = f.q
            Ps[i][k] = f.P
            Ss[i][k] = sigma_of(f)
    return qs, Ps, Ss, statuses


@pytest.fixture(scope="module")
def paper_length_run(clib_float, clib_double):
    filters = [Ekf(SETTINGS), CEkf(SETTINGS, library=clib_double), CEkf(SETTINGS, library=clib_float)]
    return run_side_by_side(filters, *hover(N_PAPER))


def test_double_build_matches_reference_at_every_step(paper_length_run):
    (q_ref, q_dbl, _), (P_ref, P_dbl, _), (S_ref, S_dbl, _), statuses = paper_length_run
    assert set(statuses) == {0}
    dq = np.abs(q_dbl - q_ref).max()
    print(f"\ndouble build vs pyref over {N_PAPER} steps: max|Δq| = {dq:.2e} ({in_eps(dq, N_PAPER):.2g} √n·ε)")
    gP = assert_relative(P_dbl, P_ref, double_cov_tol(N_PAPER, "hover"), "double P")
    gS = assert_relative(S_dbl, S_ref, double_cov_tol(N_PAPER, "hover"), "double Σ")
    print(f"relative ΔP {gP.max():.2e} ({in_eps(gP.max(), N_PAPER):.2g} √n·ε), "
          f"ΔΣ {gS.max():.2e} ({in_eps(gS.max(), N_PAPER):.2g} √n·ε)")
    assert dq <= double_tol(N_PAPER, "hover")


def test_float_build_matches_reference_over_the_whole_run(paper_length_run):
    (q_ref, _, q_flt), (P_ref, _, P_flt), (S_ref, _, S_flt), _ = paper_length_run
    dq = np.abs(q_flt - q_ref).max(axis=1)
    gP = assert_relative(P_flt, P_ref, FLOAT_COV_TOL["hover"], "float P")
    gS = assert_relative(S_flt, S_ref, FLOAT_COV_TOL["hover"], "float Σ")
    print(f"\nfloat build vs pyref: max|Δq| = {dq.max():.2e} (median {np.median(dq):.2e}), "
          f"relative ΔP {gP.max():.2e}, ΔΣ {gS.max():.2e}")
    assert dq.max() <= FLOAT_TOL
    # no drift: the error over the last tenth is no worse than a few times the first tenth's
    tenth = len(dq) // 10
    assert dq[-tenth:].max() <= 5 * max(dq[:tenth].max(), 1e-7)
    assert gS[-tenth:].max() <= 5 * max(gS[:tenth].max(), 1e-6)


def test_the_run_is_a_real_filter(paper_length_run):
    """The compared trajectories are a working estimate, not trivially equal constants."""
    (q_ref, _, _), (P_ref, _, _), _, _ = paper_length_run
    yaw = np.unwrap(np.arctan2(2 * (q_ref[:, 0] * q_ref[:, 3] + q_ref[:, 1] * q_ref[:, 2]),
                               1 - 2 * (q_ref[:, 2] ** 2 + q_ref[:, 3] ** 2)))
    assert np.ptp(yaw) > 0.5  # the hover turns (net change ~1.4 rad, range smaller)
    assert np.all(np.linalg.eigvalsh(P_ref[-1]) > 0)


@pytest.mark.parametrize("transition, heading", [("exact", "full"), ("linear", "paper")])
def test_kernel_options_match_reference(tmp_path, transition, heading):
    generate(tmp_path, "double", options=FilterOptions(transition, heading))
    lib = CLibrary("double", path=build("double", generated_dir=tmp_path, out_dir=tmp_path))
    settings = EkfSettings(gyro_sigma=0.02, accel_sigma=0.1, heading_sigma=0.01, transition=transition,
                           heading_model=heading)
    t_ns, gyro, accel, heading_meas = hover(2000, seed=5)
    if heading == "paper":
        heading_meas = heading_meas - heading_meas[0] + 0.2  # keep |ψ| < π/2, where Eq. 31 is valid
    (q_ref, q_c), (P_ref, P_c), (S_ref, S_c), statuses = run_side_by_side(
        [Ekf(settings), CEkf(settings, library=lib)], t_ns, gyro, accel, heading_meas)
    assert set(statuses) == {0}
    n, dq = len(t_ns), np.abs(q_c - q_ref).max()
    gP, gS = relative_gaps(P_c, P_ref).max(), relative_gaps(S_c, S_ref).max()
    print(f"\n{transition}/{heading} double vs pyref, {n} steps: conditions q {in_eps(dq, n):.2g}, "
          f"P {in_eps(gP, n):.2g}, Σ {in_eps(gS, n):.2g} (of √n·ε)")
    assert dq <= double_tol(n, "options")
    assert_relative(P_c, P_ref, double_cov_tol(n, "options"), "double P")
    assert_relative(S_c, S_ref, double_cov_tol(n, "options"), "double Σ")


def test_state_is_the_references_error_covariance(clib_double):
    """The C keeps q and Σ only; Σ is E(q)ᵀ P E(q) of the 4-state reference, P = E Σ Eᵀ + NORM_VAR q qᵀ."""
    ref, c = Ekf(SETTINGS), CEkf(SETTINGS, library=clib_double)
    t_ns, gyro, accel, heading = hover(400, seed=11)
    run_side_by_side([ref, c], t_ns, gyro, accel, heading)
    Sigma = error_covariance(ref.q, ref.P)
    gap = np.abs(c.Sigma - Sigma).max() / np.abs(Sigma).max()
    print(f"\nΣ after 400 steps, double C vs pyref: {gap:.1e} of max|Σ| ({in_eps(gap, 400):.2g} √n·ε)")
    assert gap <= double_cov_tol(400, "short")
    E = tangent_basis(ref.q)
    np.testing.assert_allclose(ref.P, E @ Sigma @ E.T + NORM_VAR * np.outer(ref.q, ref.q), atol=1e-17)
    assert Sigma[2, 2] > 2 * max(Sigma[0, 0], Sigma[1, 1])  # the yaw, least observed, has the largest variance
