"""The session's shared fixtures (the builders and runners themselves live in tests.support)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from calib.model import Model, load_model
from tests.support.campaigns import Simulated, identify_folder
from tests.support.paths import FIXTURE, FIXTURE_TRUTH, NOMINAL_PATH
from tests.support.shared import shared_root, value_once

# The property tests draw the same examples in every run (derived from each test): a fresh
# clone's run is then the run that was checked here, and a failure is repeatable. To explore
# new examples: HYPOTHESIS_PROFILE=explore (docs/WORKING.md).
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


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


#: the test files that take longest (s, summed durations on the 2-core CI machine, pytest
#: --durations), longest first. pytest-xdist's ``--dist loadfile`` hands whole files to the
#: workers in collection order; left in alphabetical order, test_slurm and test_workflow come
#: last and run alone for minutes while the other workers idle. Longest first, the short
#: files fill the gaps at the end (longest-processing-time scheduling).
LONGEST_FIRST = (
    "test_slurm.py",  # ~280, mostly waiting for SLURM: best beside CPU-heavy files
    "test_endeffector.py",  # ~210: makes most of the 20 simulated campaigns (shared)
    "test_workflow.py",  # ~180
    "test_fleet.py",  # ~160
    "test_history.py",  # ~95
    "test_plan_prediction.py",  # ~90: a plan measured on 6 robots
    "test_corpus.py",  # ~80: 15 bad campaigns through snakemake, the other 43 by the check
    "test_campaign_identity.py",  # ~70
    "test_report_certificate.py",  # ~65: the PDF in Chromium
    "test_recovery.py",  # ~60
    "test_cli.py",  # ~50
    "test_coverage.py",  # ~50: the campaigns with errors outside the model
    "test_stations.py",  # ~45
    "test_browser_check.py",  # ~45
    "test_plan.py",  # ~25
    "test_identify.py",  # ~20
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    order = {id(item): k for k, item in enumerate(items)}
    items.sort(key=lambda item: (rank.get(item.path.name, len(rank)), order[id(item)]))
