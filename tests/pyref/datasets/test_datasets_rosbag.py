"""ROS bags in: bags written by rosbags' own writers from the simulator give the ASL run's results exactly;
bad bags give a clear error or a counted skip."""
import filecmp
import json

import numpy as np
import pytest

from support.bags import write_bag
from hoverfuse.pyref.app.cli import main as cli
from hoverfuse.pyref.datasets import asl, rosbag
from hoverfuse.pyref.sim.simulator import simulate

OUTPUTS = ("fused.tum", "imu_only.tum", "estimates.csv", "estimates_imu_only.csv", "visual_yaw.csv")


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return simulate(tmp_path_factory.mktemp("bagseq") / "hover", duration=3.0, seed=8)


@pytest.fixture(scope="module")
def asl_run(seq, tmp_path_factory):
    out = tmp_path_factory.mktemp("aslrun")
    assert cli(["run", str(seq), "--out", str(out), "--no-progress"]) == 0
    return out


def calibration(seq):
    return ["--calibration", str(seq / "mav0" / "cam0" / "sensor.yaml"),
            "--imu-calibration", str(seq / "mav0" / "imu0" / "sensor.yaml")]


def run_bag(bag, out, *extra):
    return cli(["run", str(bag), "--out", str(out), "--no-progress", *extra])


@pytest.mark.parametrize("ros,images,suffix", [(1, "mono8", ".bag"), (2, "png", ""), (2, "bgr8", ""), (1, "rgb8", ".bag")])
def test_bag_run_equals_the_asl_run(seq, asl_run, tmp_path, ros, images, suffix):
    bag = write_bag(seq, tmp_path / f"hover{suffix}", ros=ros, images=images)
    assert run_bag(bag, tmp_path / "out", *calibration(seq)) == 0
    assert [n for n in OUTPUTS if not filecmp.cmp(asl_run / n, tmp_path / "out" / n, shallow=False)] == []
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["bag"]["topics"]["image"].startswith("/cam0/image_raw")
    assert summary["bag"]["frames"]["corrupt_image"] == 0
    # the converted sequence is kept, with its ground truth, so evaluate can score the run
    gt_bag = asl.read_groundtruth(tmp_path / "out" / "sequence")
    gt = asl.read_groundtruth(seq)
    np.testing.assert_array_equal(gt_bag.t_ns, gt.t_ns)
    np.testing.assert_allclose(gt_bag.q, gt.q, rtol=0, atol=1e-15)
    assert cli(["evaluate", str(tmp_path / "out"), "--groundtruth", str(tmp_path / "out" / "sequence"),
                "--no-plots"]) == 0


def test_out_of_order_and_repeated_imu_stamps_are_sorted_and_counted(seq, asl_run, tmp_path):
    n = len(asl.read_imu(seq / "mav0" / "imu0").t_ns)
    order = list(range(n))
    order[10], order[11] = order[11], order[10]
    order[300:303] = [302, 300, 301]
    order.insert(50, 49)  # one message recorded twice
    bag = write_bag(seq, tmp_path / "shuffled.bag", ros=1, imu_order=order)
    assert run_bag(bag, tmp_path / "out", *calibration(seq)) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["bag"]["imu"] == {"samples": n, "out_of_order": 3, "duplicate_stamp": 1}
    assert [name for name in OUTPUTS if not filecmp.cmp(asl_run / name, tmp_path / "out" / name, shallow=False)] == []


@pytest.mark.parametrize("ros,images", [(1, "mono8"), (2, "png")])
def test_a_corrupt_image_is_a_counted_missing_frame(seq, tmp_path, ros, images):
    bag = write_bag(seq, tmp_path / ("bad.bag" if ros == 1 else "bad"), ros=ros, images=images, corrupt_frame=4)
    assert run_bag(bag, tmp_path / "out", *calibration(seq)) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["bag"]["frames"]["corrupt_image"] == 1
    # improved mode's first keyframe waits a frame for the filter's tilt (fusion.LEVEL_TILT_SIGMA)
    assert summary["frames"]["skipped"] == {"tilt_unknown": 1, "first_frame": 1, "no_image": 1}
    vis = np.loadtxt(tmp_path / "out" / "visual_yaw.csv", delimiter=",", skiprows=1)
    assert vis[4, 2] == 0 and np.isnan(vis[4, 1]) and vis[5:, 2].all()


def test_missing_and_ambiguous_topics_are_clear_errors(seq, tmp_path, capsys):
    bag = write_bag(seq, tmp_path / "hover.bag", ros=1, images="mono8")
    assert run_bag(bag, tmp_path / "a", "--imu-topic", "/nope", *calibration(seq)) == 2
    err = capsys.readouterr().err
    assert "--imu-topic /nope: no such topic" in err and "/imu0" in err
    assert run_bag(bag, tmp_path / "b", "--image-topic", "/imu0", *calibration(seq)) == 2
    assert "carries sensor_msgs/msg/Imu" in capsys.readouterr().err
    no_imu = write_bag(seq, tmp_path / "noimu.bag", ros=1, images="mono8", skip_topics=("imu",))
    assert run_bag(no_imu, tmp_path / "c", *calibration(seq)) == 2
    assert "no IMU topic" in capsys.readouterr().err
    with pytest.raises(rosbag.BagError, match="several IMU topics"):
        rosbag.choose_topics({"/imu0": "sensor_msgs/msg/Imu", "/imu1": "sensor_msgs/msg/Imu"})
    assert rosbag.choose_topics({"/imu0": "sensor_msgs/msg/Imu", "/imu1": "sensor_msgs/msg/Imu"}, imu="/imu1").imu == "/imu1"


def test_no_calibration_is_a_clear_error_and_camera_info_is_the_fallback(seq, tmp_path, capsys):
    bag = write_bag(seq, tmp_path / "hover.bag", ros=1, images="mono8")
    assert run_bag(bag, tmp_path / "a") == 2
    assert "no camera calibration" in capsys.readouterr().err
    bag = write_bag(seq, tmp_path / "info.bag", ros=1, images="mono8", camera_info=True)
    report = rosbag.convert(bag, tmp_path / "conv")
    assert "mounting assumed downward" in report["camera"]
    cam, cam_sim = asl.read_camera(tmp_path / "conv" / "mav0" / "cam0").camera, asl.read_camera(seq / "mav0" / "cam0").camera
    assert (cam.width, cam.height, cam.fu, cam.fv, cam.cu, cam.cv) == (cam_sim.width, cam_sim.height, cam_sim.fu,
                                                                       cam_sim.fv, cam_sim.cu, cam_sim.cv)
    np.testing.assert_array_equal(cam.R_BS, np.diag([1.0, -1.0, -1.0]))


def test_convert_writes_an_asl_folder(seq, tmp_path, capsys):
    bag = write_bag(seq, tmp_path / "hover", ros=2, images="png")
    assert cli(["convert", str(bag), str(tmp_path / "asl"), *calibration(seq)]) == 0
    assert "IMU samples" in capsys.readouterr().out
    s, ref = asl.read_sequence(tmp_path / "asl"), asl.read_sequence(seq)
    np.testing.assert_array_equal(s.imu.t_ns, ref.imu.t_ns)
    np.testing.assert_array_equal(s.imu.gyro, ref.imu.gyro)
    np.testing.assert_array_equal(s.cam.t_ns, ref.cam.t_ns)
    np.testing.assert_array_equal(asl.load_frame(s.cam, 7), asl.load_frame(ref.cam, 7))
    assert cli(["convert", str(bag), str(tmp_path / "asl")]) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err
    assert cli(["convert", str(tmp_path / "nothing.bag"), str(tmp_path / "x")]) == 2
