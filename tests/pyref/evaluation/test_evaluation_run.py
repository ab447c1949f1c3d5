"""`hoverfuse evaluate` on a real short run: the peers side by side, the figures, and evo on our files."""
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import tum
from hoverfuse.pyref.evaluation import evaluate, peers
from hoverfuse.pyref.sim.simulator import simulate

INSTALLED = [name for name in ("vqf", "imufusion", "madgwick") if peers.missing(name) is None]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("evalrun")
    seq = simulate(root / "hover", duration=5.0, seed=5)
    assert cli(["run", str(seq), "--out", str(root / "run"), "--no-progress"]) == 0
    return seq, root / "run"


def test_peers_are_added_columns_and_lines(short_run, tmp_path, capsys):
    if not {"vqf", "imufusion"} <= set(INSTALLED):
        pytest.skip("the bench extra is not installed: pip install 'hoverfuse[bench]'")
    seq, run = short_run
    out = tmp_path / "eval"
    assert cli(["evaluate", str(run), "--groundtruth", str(seq), "--out", str(out), "--peers", ",".join(INSTALLED)]) == 0
    r = json.loads((out / "report.json").read_text())
    assert list(r["peers"]) == INSTALLED and r["peers_missing"] == {}
    for name, sec in r["peers"].items():
        assert sec["source"] == f"peer {name}" and sec["samples"]["evaluated"] == r["fused"]["samples"]["evaluated"]
        for angle in ("roll", "pitch"):  # a sane 6D filter on a gentle hover
            assert sec["errors"][angle]["rmse"] < 0.03, (name, angle)
    # the headline stays ours: the IMU+camera filter, then the peers as added columns
    md = (out / "report.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| metric"))
    assert header.index("IMU/camera EKF") < header.index("vqf (peer)") < header.index("imufusion (peer)")
    assert "errors_rpy.png" in r["plots"] and "![errors_rpy.png](errors_rpy.png)" in md
    printed = capsys.readouterr().out
    assert "vqf" in printed and "imufusion" in printed


def test_peer_errors_are_the_peers_own(short_run, tmp_path):
    """vqf's roll error from the report equals one computed here from vqf's output and the ground truth."""
    if "vqf" not in INSTALLED:
        pytest.skip("vqf not installed: pip install vqf")
    import vqf
    from hoverfuse.pyref.datasets import asl

    seq, run = short_run
    r = evaluate.evaluate_run(run, seq, tmp_path / "e", plots=False, peer_names="vqf")
    s = asl.read_sequence(seq)
    q = vqf.VQF(0.005).updateBatch(np.ascontiguousarray(s.imu.gyro), np.ascontiguousarray(s.imu.accel))["quat6D"]
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), w * w - x * x - y * y + z * z)
    gw, gx, gy, gz = s.groundtruth.q.T  # simulator ground truth at the IMU timestamps
    roll_gt = np.arctan2(2 * (gw * gx + gy * gz), gw * gw - gx * gx - gy * gy + gz * gz)
    assert np.array_equal(s.groundtruth.t_ns, s.imu.t_ns)
    expected = float(np.sqrt(np.mean((roll - roll_gt) ** 2)))
    assert r["peers"]["vqf"]["errors"]["roll"]["rmse"] == pytest.approx(expected, rel=0.05)


def test_peers_find_the_imu_from_a_groundtruth_csv(short_run, tmp_path):
    """--groundtruth may name the ground truth's data.csv; the peers still find the sequence's IMU."""
    seq, run = short_run
    gt_csv = seq / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    by_csv = evaluate.evaluate_run(run, gt_csv, tmp_path / "csv", plots=False, peer_names="vqf")
    by_seq = evaluate.evaluate_run(run, seq, tmp_path / "seq", plots=False, peer_names="vqf")
    assert by_csv["peers"]["vqf"]["errors"] == by_seq["peers"]["vqf"]["errors"]


def test_a_run_without_a_camera_evaluates(short_run, tmp_path):
    """An IMU-only sequence (no cam0, e.g. a bag without images): no visual_yaw.csv, and evaluate works."""
    import shutil

    seq, _ = short_run
    imu_only = tmp_path / "imu_only"
    shutil.copytree(seq, imu_only)
    shutil.rmtree(imu_only / "mav0" / "cam0")
    assert cli(["run", str(imu_only), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    assert not (tmp_path / "run" / "visual_yaw.csv").exists()
    r = evaluate.evaluate_run(tmp_path / "run", imu_only, tmp_path / "eval", plots=False)
    assert "visual" not in r and r["fused"]["samples"]["evaluated"] == 1000
    assert r["fused"]["errors"]["roll"]["rmse"] < 0.03


def test_a_missing_peer_is_named_with_its_pip_command(short_run, tmp_path, monkeypatch, capsys):
    seq, run = short_run
    monkeypatch.setitem(peers.PEERS, "vqf", ("hoverfuse_no_such_module", "vqf", None))
    r = evaluate.evaluate_run(run, seq, tmp_path / "e", plots=False, peer_names="vqf")
    assert "peers" not in r and "pip install vqf" in r["peers_missing"]["vqf"]
    assert "pip install vqf" in capsys.readouterr().err
    assert "pip install vqf" in (tmp_path / "e" / "report.md").read_text()
    assert r["fused"]["errors"]["yaw"]["max_abs"] < 0.05  # the rest of the evaluation is unaffected


def test_an_unknown_peer_is_an_error(short_run, capsys):
    seq, run = short_run
    assert cli(["evaluate", str(run), "--groundtruth", str(seq), "--peers", "kalman9000", "--no-plots"]) == 2
    assert "kalman9000" in capsys.readouterr().err


def angle_rmse_deg(q_gt, q_est):
    """evo's APE angle_deg after --align_origin, computed here: R_gt0 R_est0ᵀ applied to every estimate."""
    from hoverfuse.pyref.evaluation import metrics as m

    align = m.quat_mul(q_gt[:1], m.quat_conj(q_est[:1]))
    q_al = m.quat_mul(np.repeat(align, len(q_est), axis=0), q_est)
    d = np.abs(np.sum(q_al * q_gt, axis=1)) / np.linalg.norm(q_al, axis=1) / np.linalg.norm(q_gt, axis=1)
    return float(np.sqrt(np.mean(np.degrees(2 * np.arccos(np.clip(d, -1, 1))) ** 2)))


def evo(tool, *args, cwd):
    exe = Path(sys.executable).parent / tool
    if not exe.exists():
        pytest.skip(f"{tool} not found: pip install evo (in the test extra)")
    env = dict(os.environ, HOME=str(cwd), MPLBACKEND="Agg")  # evo keeps its settings under ~/.evo
    return subprocess.run([str(exe), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_evo_reads_and_aligns_our_output(short_run, tmp_path):
    seq, run = short_run
    evaluate.evaluate_run(run, seq, tmp_path, plots=False)
    gt = tmp_path / "groundtruth.tum"
    result = evo("evo_ape", "tum", str(gt), str(run / "fused.tum"), "--pose_relation", "angle_deg",
                 "--align_origin", "--save_results", str(tmp_path / "ape.zip"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(tmp_path / "ape.zip") as z:
        stats = json.loads(z.read("stats.json"))
    _, _, q_gt = tum.read_tum(gt)
    _, _, q_est = tum.read_tum(run / "fused.tum")
    assert len(q_gt) == len(q_est)  # the same IMU timestamps: evo pairs every pose
    assert stats["rmse"] == pytest.approx(angle_rmse_deg(q_gt, q_est), rel=1e-6)
    assert 0 < stats["rmse"] < 2.0  # degrees, on a 5 s hover
    rpe = evo("evo_rpe", "tum", str(gt), str(run / "fused.tum"), "--pose_relation", "angle_deg",
              "--delta", "200", "--delta_unit", "f", cwd=tmp_path)  # 1 s at 200 Hz
    assert rpe.returncode == 0, rpe.stderr
    assert "rmse" in rpe.stdout
