"""The repository's folders and files that the tests read (never write)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NOMINAL_PATH = ROOT / "raw" / "nominal.yaml"
FIXTURE = ROOT / "raw" / "fixture"
FIXTURE_TRUTH = ROOT / "tests" / "data" / "fixture_truth.yaml"
#: the 20 seeds of the uncertainty checks; the first five are also the acceptance campaigns
SEEDS = tuple(range(101, 121))
