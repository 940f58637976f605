"""Mission test fixtures: the detector, loaded once, and one shared stand-in mission."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the suite imports in importlib mode
from standin import run_standin  # noqa: E402


@pytest.fixture(scope="session")
def detector():
    from firebot.detection.detector import Detector

    return Detector.load()


@pytest.fixture(scope="session")
def mission_run(tmp_path_factory, detector):
    """One stand-in mission of seed 0 (three viewpoints), shared by the report tests."""
    out = tmp_path_factory.mktemp("mission") / "run"
    results = run_standin(out, detector=detector)
    return out, results
