"""docs/datasheet.md's worked examples recomputed from the datasheet figures in its own table: every
converted number in the bullets and every sensor.yaml value, against the conversion formulas (the doc
prints 5 significant digits: a relative rounding of at most 5e-5, so 1e-4 is the bound)."""
import math
import re
from pathlib import Path

import pytest
import yaml

DOC = Path(__file__).resolve().parents[2] / "docs" / "datasheet.md"
G0 = 9.80665  # standard gravity, the g of a datasheet's µg
PARTS = ("ICM-42688-P", "BMI088")


def _figures(text: str) -> dict:
    """{part: (gyro ND °/s/√Hz, accel ND µg/√Hz, bias instability °/h, τ_B s, rate Hz)} from the table."""
    out = {}
    for part in PARTS:
        row = re.search(rf"^\| {re.escape(part)} \|(.*)\|$", text, re.M).group(1)
        out[part] = tuple(float(re.match(r"\s*([\d.]+)", c).group(1)) for c in row.split("|"))
    return out


def expected(gyro_nd, accel_nd, bias_deg_h, tau, rate) -> dict:
    n_g, n_a = gyro_nd * math.pi / 180, accel_nd * 1e-6 * G0
    b = bias_deg_h * math.pi / 180 / 3600
    return {"n_g": n_g, "n_a": n_a, "b": b, "K": b * math.sqrt(3 / tau),
            "σω": n_g * math.sqrt(rate), "σa": n_a * math.sqrt(rate)}


def _section(text: str, part: str) -> str:
    start = text.index(f"**{part}:**")
    end = min((text.index(f"**{p}:**") for p in PARTS if text.find(f"**{p}:**") > start), default=len(text))
    return text[start:end]


def _worked(section: str) -> dict:
    """The last number of each bullet ('- n_g = ... = X unit') and the per-sample σ's."""
    found = {}
    for name in ("n_g", "n_a", "b", "K"):
        found[name] = float(re.search(rf"^- {name} = .* = ([\d.e+-]+) ", section, re.M).group(1))
    m = re.search(r"σω = ([\d.e+-]+) rad/s and σa = ([\d.e+-]+) m/s²", section)
    found["σω"], found["σa"] = float(m.group(1)), float(m.group(2))
    return found


@pytest.mark.parametrize("part", PARTS)
def test_the_worked_numbers_follow_from_the_datasheet_figures(part):
    text = DOC.read_text(encoding="utf-8")
    want = expected(*_figures(text)[part])
    got = _worked(_section(text, part))
    for name, value in want.items():
        assert got[name] == pytest.approx(value, rel=1e-4), name


@pytest.mark.parametrize("part", PARTS)
def test_the_sensor_yaml_block_holds_the_worked_numbers(part):
    text = DOC.read_text(encoding="utf-8")
    block = re.search(r"```yaml\n(.*?)```", _section(text, part), re.S).group(1)
    data = yaml.safe_load(block)
    want = expected(*_figures(text)[part])
    assert data["rate_hz"] == _figures(text)[part][4]
    assert float(data["gyroscope_noise_density"]) == pytest.approx(want["n_g"], rel=1e-4)
    assert float(data["accelerometer_noise_density"]) == pytest.approx(want["n_a"], rel=1e-4)
    assert float(data["gyroscope_random_walk"]) == pytest.approx(want["K"], rel=1e-4)


def test_the_check_catches_a_wrong_number():
    """A worked number off by 1 % in a copy of the doc fails the comparison."""
    text = DOC.read_text(encoding="utf-8").replace("4.8869e-05 rad/s/√Hz", "4.9358e-05 rad/s/√Hz", 1)
    got = _worked(_section(text, "ICM-42688-P"))
    assert got["n_g"] != pytest.approx(expected(*_figures(text)["ICM-42688-P"])["n_g"], rel=1e-4)
