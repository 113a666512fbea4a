"""A package's names imported from their modules when first used (:pep:`562`).

A package whose ``__init__`` imports every module's names makes importing any one of its
modules import them all: the ingest's ``calib.identify.stations`` would import the
end-effector fit and scipy's optimisers. With :func:`lazy_names` the ``__init__`` names where
each name is defined and imports it on first use; its ``if TYPE_CHECKING:`` imports say the same
to mypy and to the code hash (:mod:`calib.runtime.codehash`).

Examples
--------
>>> getattr_, dir_ = lazy_names("calib.fit", {"fit_line": "calib.fit.line"})
>>> getattr_("fit_line").__module__
'calib.fit.line'
>>> getattr_("fit_spline")
Traceback (most recent call last):
...
AttributeError: module 'calib.fit' has no attribute 'fit_spline'
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_names(package: str, where: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package named ``package``: ``where`` maps each lazy
    name to the module that defines it."""

    def __getattr__(name: str) -> Any:
        if name in where:
            return getattr(importlib.import_module(where[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *where})

    return __getattr__, __dir__
