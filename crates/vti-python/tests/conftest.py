"""Shared fixtures: a daemon per test module, started and stopped by the test (watchdog: every
wait has a timeout; the daemon is killed if it does not stop)."""

import os
import tempfile
from pathlib import Path

import pytest

import vti

ROOT = Path(__file__).resolve().parents[3]


def vti_bin() -> Path:
    return vti.find_vti(os.environ.get("VTI_BIN") or ROOT / "target" / "debug" / "vti")


SMALL_TERRAIN = """
[terrain]
columns = [60, 24]
layers = 20
origin_m = [0.0, -0.3048]
influence_radius_m = 0.6
"""


def daemon_config(dt_s: float = 0.05, extra: str = "", terrain: str = SMALL_TERRAIN) -> str:
    return (
        f"dt_s = {dt_s}\nlock_step_min_wheels = 1\ncheckpoint_every_s = 0.0\nbackend = \"cpu\"\n"
        f"stats_period_s = 1000.0\n{extra}\n{terrain}"
    )


@pytest.fixture
def daemon():
    d = vti.Daemon(daemon_config(), vti_bin=vti_bin())
    with d:
        yield d
    assert d.proc is None


@pytest.fixture
def tmp_out():
    with tempfile.TemporaryDirectory(prefix="vti-pytest-") as t:
        yield Path(t)
