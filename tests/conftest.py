"""The session's shared fixtures (the builders and runners themselves live in tests.support)."""

from __future__ import annotations

from pathlib import Path

import pytest

from calib.model import Model, load_model
from tests.support.campaigns import Simulated, identify_folder
from tests.support.paths import FIXTURE, FIXTURE_TRUTH, NOMINAL_PATH
from tests.support.shared import shared_root, value_once


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of what this session makes once for every worker (tests.support.shared)."""
    return shared_root(tmp_path_factory)


@pytest.fixture(scope="session")
def campaigns_dir(shared_dir: Path) -> str:
    """Where the simulated campaigns of tests.support.campaigns are written, once per session."""
    return str(shared_dir)


@pytest.fixture(scope="session")
def fixture_result(shared_dir: Path) -> Simulated:
    """raw/fixture identified in memory, with its truth."""
    return value_once(shared_dir, "fixture-identified", lambda: identify_folder(FIXTURE, load_model(FIXTURE_TRUTH)))


@pytest.fixture(scope="session")
def nominal() -> Model:
    return load_model(NOMINAL_PATH)
