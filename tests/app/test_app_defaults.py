"""One default: `hoverfuse run`'s filter is the C library's (hf_bias_default_settings) field for field, but
for what the sequence states (sensor.yaml's noise densities and random walks) and the σ of headings that
come without their own (the paper visual mode's, a property of that measurement); its visual mode is
improved mode."""
import types

from hoverfuse.firmware_c.bias_binding import MODELS, SETTINGS_FIELDS, CBiasLibrary
from hoverfuse.pyref.app import estimators
from hoverfuse.pyref.app.fusion import RunConfig
from hoverfuse.pyref.app.run_command import register
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings

FROM_THE_SEQUENCE = {"gyro_noise_density", "gyro_random_walk", "accel_random_walk", "heading_sigma"}


def _imu():
    sensor = types.SimpleNamespace(rate_hz=200.0, gyroscope_noise_density=1.7e-4, gyroscope_random_walk=None,
                                   accelerometer_noise_density=2e-3, accelerometer_random_walk=None)
    return types.SimpleNamespace(sensor=sensor)


def test_run_defaults_are_the_c_librarys():
    config = RunConfig()
    assert (config.model, config.visual_mode) == ("bias", "improved")
    run = estimators.bias_settings(_imu(), config)
    library = CBiasLibrary("double").default_settings
    assert library.model == MODELS["ga" if run.accel_bias else "g"] == 0
    differ = {name for name in SETTINGS_FIELDS if getattr(run, name) != getattr(library, name)}
    assert differ <= FROM_THE_SEQUENCE, differ
    assert run.accel_tau == library.accel_tau == BiasEkfSettings().accel_tau  # not a hover-only value


def test_the_command_line_defaults_are_runconfigs():
    import argparse

    sub = argparse.ArgumentParser().add_subparsers()
    register(sub)
    args = sub.choices["run"].parse_args(["SEQ", "--out", "OUT"])
    config = RunConfig()
    assert (args.model, args.visual_mode, args.accel_tau) == (config.model, config.visual_mode,
                                                              config.bias_accel_tau)
