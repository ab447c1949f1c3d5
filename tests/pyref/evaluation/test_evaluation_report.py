"""`hoverfuse evaluate` end to end on a synthetic run whose errors are known by construction."""
import json
import sys

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from hoverfuse.pyref.app import cli
from hoverfuse.pyref.evaluation import evaluate
from hoverfuse.pyref.evaluation import metrics as m

T0 = 1_403_636_579_000_000_000  # EuRoC-sized ns timestamps: float64 seconds would lose precision
DT = 5_000_000  # 200 Hz
SIGMA_FUSED = 0.02  # fused yaw noise [rad]
DRIFT = 0.01  # IMU-only yaw drift [rad/s]
WORLD_YAW = 0.5  # arbitrary world-yaw reference of both filters
EST_HEADER = ("#timestamp [ns],q0,q1,q2,q3,roll,pitch,yaw,P00,P11,P22,P33,innov_ax,innov_ay,innov_az,nis_a,"
              "innov_hc,innov_hs,nis_h,status_predict,status_accel,status_heading")


def q_euler(roll, pitch, yaw):
    def axis(a, ang):
        q = np.zeros((len(ang), 4))
        q[:, 0], q[:, a] = np.cos(ang / 2), np.sin(ang / 2)
        return q
    return m.quat_mul(m.quat_mul(axis(3, yaw), axis(2, pitch)), axis(1, roll))


def gt_q(t):
    return q_euler(0.05 * np.sin(0.7 * t), 0.04 * np.cos(0.5 * t), -2.0 + 0.6 * np.sin(0.3 * t))


def eps_brute(e, N):
    w = sliding_window_view(np.asarray(e), N + 1)
    return (np.abs(w - w[:, :1]).sum(axis=1) / N)


def write_estimates(path, t_ns, q, P, status_heading):
    eul = m.euler_from_quat(q)
    with open(path, "w") as f:
        f.write(EST_HEADER + "\n")
        for i in range(len(t_ns)):
            head = status_heading[i]
            vals = [*q[i], *eul[i], *P[i], 0.01, -0.02, 0.0, 1.5,
                    *( (0.001, -0.002, 0.4) if head >= 0 else (np.nan,) * 3), 0, 0, head]
            f.write(f"{t_ns[i]}," + ",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in vals) + "\n")


def write_tum(path, t_ns, q):
    with open(path, "w") as f:
        f.write("# t tx ty tz qx qy qz qw\n")
        for t, (w, x, y, z) in zip(t_ns, q):
            f.write(f"{t // 10**9}.{t % 10**9:09d} 0 0 0 {x:.12f} {y:.12f} {z:.12f} {w:.12f}\n")


@pytest.fixture
def dataset(tmp_path):
    rng = np.random.default_rng(7)
    # ground truth 1 s before to 10 s after the run start
    t_gt_ns = T0 + DT * np.arange(-200, 2001)
    gt = tmp_path / "seq" / "mav0" / "state_groundtruth_estimate0"
    gt.mkdir(parents=True)
    q_gt = gt_q((t_gt_ns - T0) / 1e9)
    with open(gt / "data.csv", "w") as f:  # written by hand: a float64 column would round the ns stamps
        f.write("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n")
        for tn, q in zip(t_gt_ns, q_gt):
            f.write(f"{tn},0,0,0," + ",".join(repr(float(v)) for v in q) + "\n")

    # estimates run 0.5 s past the ground truth: those 100 samples must be dropped and counted
    t_ns = T0 + DT * np.arange(0, 2101)
    t = (t_ns - T0) / 1e9
    q_true = gt_q(t)
    run = tmp_path / "run"
    run.mkdir()
    q_imu = m.quat_mul(m.quat_from_yaw(WORLD_YAW + DRIFT * t), q_true)
    delta = rng.normal(0, SIGMA_FUSED, len(t))
    delta[0] = 0.0  # the alignment uses the first sample: keep it unbiased
    q_fus = m.quat_mul(m.quat_from_yaw(WORLD_YAW + delta), q_true)
    # P of the fused filter from the known noise: δq ≈ (δ/2) e_z ⊗ q in the filter's own world frame
    q_ref = m.quat_mul(m.quat_from_yaw(np.full(len(t), WORLD_YAW)), q_true)
    c = m.quat_mul(np.array([0.0, 0.0, 0.0, 1.0]), q_ref)
    P_fus = (SIGMA_FUSED / 2) ** 2 * c**2 + 1e-10
    heading = np.where(np.arange(len(t)) % 10 == 0, 0, -1)
    heading[[100, 500, 900]] = 3  # three rejected heading updates
    write_estimates(run / "estimates.csv", t_ns, q_fus, P_fus, heading)
    write_estimates(run / "estimates_imu_only.csv", t_ns, q_imu, np.full((len(t), 4), 1e-4), np.full(len(t), -1))
    write_tum(run / "fused.tum", t_ns, q_fus)
    write_tum(run / "imu_only.tum", t_ns, q_imu)

    # visual yaw at 20 fps: accumulated (starts at 0) plus a random walk; 5 invalid frames, 9 past the GT
    f_ns = T0 + 10 * DT * np.arange(210)
    tf = (f_ns - T0) / 1e9
    psi_gt = m.euler_from_quat(gt_q(tf))[:, 2]
    rw = np.concatenate([[0.0], np.cumsum(rng.normal(0, 0.003, len(tf) - 1))])
    valid = np.ones(len(tf), bool)
    valid[40:45] = False
    yaw_vis = np.where(valid, psi_gt - psi_gt[0] + rw, np.nan)
    with open(run / "visual_yaw.csv", "w") as f:
        f.write("#timestamp [ns],yaw [rad],valid\n")
        for a, b, v in zip(f_ns, yaw_vis, valid):
            f.write(f"{a},{float(b)!r},{int(v)}\n")
    (run / "summary.json").write_text(json.dumps({"frames": 210, "imu_samples": 2101}))

    inside, vis_in = t <= 10.0, valid & (tf <= 10.0)
    truth = dict(t=t[inside], delta=delta[inside], q_fus=q_fus[inside], q_ref=q_ref[inside], P=P_fus[inside],
                 rw=rw[vis_in], psi_gt=psi_gt[vis_in], delta_frames=delta[::10][:201], tf=tf)
    return run, tmp_path / "seq", truth


def test_end_to_end_cli(dataset, tmp_path):
    run, seq, k = dataset
    out = tmp_path / "eval"
    assert cli.main(["evaluate", str(run), "--groundtruth", str(seq), "--out", str(out)]) == 0
    r = json.loads((out / "report.json").read_text())
    approx = lambda x: pytest.approx(x, rel=1e-9, abs=1e-12)  # noqa: E731

    imu = r["imu_only"]
    assert imu["samples"] == {"total": 2101, "evaluated": 2001, "outside_groundtruth": 100}
    assert imu["yaw_offset"] == approx(-WORLD_YAW)
    assert imu["errors"]["yaw"]["max_abs"] == approx(0.1)  # 0.01 rad/s over 10 s
    assert imu["errors"]["yaw"]["rmse"] == approx(DRIFT * np.sqrt(np.mean(k["t"] ** 2)))
    for a in ("roll", "pitch"):
        assert imu["errors"][a]["max_abs"] < 1e-12 and imu["alpha"][a] == approx(1.0)
    G = np.unwrap(m.euler_from_quat(m.quat_mul(m.quat_from_yaw(np.zeros(1)), gt_q(k["t"])))[:, 2])
    E = G + DRIFT * k["t"]
    assert imu["alpha"]["yaw"] == approx(E @ G / np.linalg.norm(E) / np.linalg.norm(G))
    # linear drift d per step: ε_N = d (N+1)/2 exactly (per IMU sample and per frame)
    assert imu["eps100_samples"]["max"] == approx(DRIFT * 0.005 * 101 / 2)
    assert imu["eps10"]["mean"] == approx(DRIFT * 0.05 * 11 / 2)
    assert imu["eps100"]["max"] == approx(DRIFT * 0.05 * 101 / 2)

    fus = r["fused"]
    assert fus["errors"]["yaw"]["max_abs"] == approx(np.max(np.abs(k["delta"])))
    assert fus["errors"]["yaw"]["rmse"] == approx(np.sqrt(np.mean(k["delta"] ** 2)))
    assert fus["eps10"]["mean"] == approx(eps_brute(k["delta_frames"], 10).mean())
    assert fus["eps100"]["max"] == approx(eps_brute(k["delta_frames"], 100).max())
    assert fus["eps100_samples"]["mean"] == approx(eps_brute(k["delta"], 100).mean())
    # ±3σ fraction equals the one computed from the injected errors, and is ≈ 99.7 % (P is the true noise)
    expected = np.mean(np.abs(k["q_fus"] - k["q_ref"]) <= 3 * np.sqrt(k["P"]), axis=0)
    assert [fus["sigma3_fraction"][f"q{i}"] for i in range(4)] == pytest.approx(expected, abs=1e-12)
    assert np.all(expected > 0.99)
    assert fus["updates"]["heading"] == {"attempted": 211, "accepted": 208, "rejected": 3, "nis_mean": 0.4}
    assert fus["updates"]["accel"]["accepted"] == 2101

    vis = r["visual"]
    assert vis["frames"] == {"total": 210, "valid": 205, "invalid": 5, "evaluated": 196, "outside_groundtruth": 9}
    assert vis["errors"]["yaw"]["max_abs"] == approx(np.max(np.abs(k["rw"])))
    assert vis["eps10"]["max"] == approx(eps_brute(k["rw"], 10).max())
    assert vis["eps100"]["mean"] == approx(eps_brute(k["rw"], 100).mean())
    G = k["psi_gt"]
    assert vis["alpha"]["yaw"] == approx((G + k["rw"]) @ G / np.linalg.norm(G + k["rw"]) / np.linalg.norm(G))

    assert r["run_summary"] == {"frames": 210, "imu_samples": 2101}
    assert r["time_span"]["groundtruth"] == approx([-1.0, 10.0]) and r["time_span"]["run"] == approx([0.0, 10.5])
    md = (out / "report.md").read_text()
    assert "IMU/camera EKF" in md and "| yaw max abs error" in md and "0.1000" in md

    pngs = ["fig4_visual_yaw.png", "fig5_visual_eps.png", "fig6_quaternion.png", "fig7_euler.png",
            "fig8_yaw_errors.png", "fig9_quaternion_errors.png", "errors_rpy.png"]
    assert sorted(r["plots"]) == sorted(pngs) and r["plots_skipped"] is None
    import matplotlib.image as mpimg
    for name in pngs:
        assert (out / name).stat().st_size > 10_000
        img = mpimg.imread(out / name)
        assert img.shape[0] > 300 and img[..., :3].std() > 0.05  # drawn, not blank


def test_missing_files_tum_fallback_and_no_plots(dataset, tmp_path):
    run, seq, _ = dataset
    (run / "visual_yaw.csv").unlink()
    (run / "estimates_imu_only.csv").unlink()
    (run / "summary.json").unlink()
    r = evaluate.evaluate_run(run, seq / "mav0", tmp_path / "e", plots=False)  # mav0/ itself works too
    assert "visual" not in r and "run_summary" not in r
    imu = r["imu_only"]
    assert imu["source"] == "imu_only.tum" and "sigma3_fraction" not in imu and "eps10" not in imu
    assert imu["samples"]["outside_groundtruth"] == 100  # exact ns timestamps parsed from the text
    assert imu["errors"]["yaw"]["max_abs"] == pytest.approx(0.1, abs=1e-9)
    assert "eps10" not in r["fused"] and "eps100_samples" in r["fused"]
    assert r["plots"] == [] and "no-plots" in r["plots_skipped"]
    assert not list((tmp_path / "e").glob("*.png"))
    assert "Plots skipped" in (tmp_path / "e" / "report.md").read_text()


def test_without_matplotlib(dataset, tmp_path, monkeypatch):
    run, seq, _ = dataset
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    r = evaluate.evaluate_run(run, seq, tmp_path / "e")
    assert r["plots"] == [] and "matplotlib" in r["plots_skipped"]
    assert (tmp_path / "e" / "report.json").is_file() and not list((tmp_path / "e").glob("*.png"))


def test_vicon_groundtruth_with_T_BS(dataset, tmp_path):
    run, seq, _ = dataset
    gt = seq / "mav0" / "state_groundtruth_estimate0"
    data = np.loadtxt(gt / "data.csv", delimiter=",")
    t_ns = np.loadtxt(gt / "data.csv", delimiter=",", usecols=0, dtype=np.int64)
    for p in gt.iterdir():
        p.unlink()
    gt.rmdir()
    # the Vicon marker frame S is rotated against the body: q_WS = q_WB ⊗ q_BS
    q_BS = m.quat_normalize(np.array([0.9, 0.1, -0.3, 0.2]))
    w, x, y, z = q_BS
    R = [[1 - 2*(y*y + z*z), 2*(x*y - w*z), 2*(x*z + w*y), 0.1], [2*(x*y + w*z), 1 - 2*(x*x + z*z), 2*(y*z - w*x), 0],
         [2*(x*z - w*y), 2*(y*z + w*x), 1 - 2*(x*x + y*y), 0], [0, 0, 0, 1]]
    vicon = seq / "mav0" / "vicon0"
    vicon.mkdir()
    (vicon / "sensor.yaml").write_text("%YAML:1.0\nsensor_type: visual-inertial\nT_BS:\n  cols: 4\n  rows: 4\n"
                                       f"  data: {[float(v) for row in R for v in row]}\n")
    q_WS = m.quat_mul(data[:, 4:8], q_BS)
    with open(vicon / "data.csv", "w") as f:
        f.write("#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n")
        for t, q in zip(t_ns, q_WS):
            f.write(f"{t},0,0,0," + ",".join(repr(float(v)) for v in q) + "\n")
    r = evaluate.evaluate_run(run, seq, tmp_path / "e", plots=False)
    assert r["groundtruth"].endswith("vicon0/data.csv")
    assert r["imu_only"]["errors"]["yaw"]["max_abs"] == pytest.approx(0.1, abs=1e-9)
    assert r["imu_only"]["errors"]["roll"]["max_abs"] < 1e-9


@pytest.mark.parametrize("name, content", [
    ("estimates.csv", EST_HEADER + "\n1,2,3\n"),
    ("estimates.csv", "#timestamp [ns],q0,q1\n1,1,0\n"),
    ("visual_yaw.csv", "#timestamp [ns],yaw [rad],valid\n12,abc,1\n"),
    ("fused.tum", "1.0 0 0 0 0 0 0\n"),
])
def test_malformed_input_names_the_file(dataset, tmp_path, capsys, name, content):
    run, seq, _ = dataset
    if name == "fused.tum":
        (run / "estimates.csv").unlink()
    (run / name).write_text(content)
    with pytest.raises(ValueError, match=name):
        evaluate.evaluate_run(run, seq, tmp_path / "e", plots=False)
    assert cli.main(["evaluate", str(run), "--groundtruth", str(seq), "--no-plots"]) == 2
    assert name in capsys.readouterr().err


def test_missing_groundtruth_and_empty_run(dataset, tmp_path):
    run, _, _ = dataset
    with pytest.raises(FileNotFoundError, match="ground truth"):
        evaluate.evaluate_run(run, tmp_path / "nowhere", plots=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="nothing|no estimates"):
        evaluate.evaluate_run(tmp_path / "empty", dataset[1], plots=False)
