"""The report's browser check (scripts/browser_check.py), loaded for the tests, and where Chromium is."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from tests.support.paths import ROOT

CHROMIUM = Path("/usr/bin/chromium")
SCRIPT = ROOT / "scripts" / "browser_check.py"


def _load_checker():
    spec = importlib.util.spec_from_file_location("browser_check", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    return module


#: scripts/browser_check.py as a module
bc = _load_checker()
