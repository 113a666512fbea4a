"""Where the Snakemake workflow is: the repository checkout, or the copy in the installed package.

The workflow (``Snakefile``, ``workflow/``, ``config/config.yaml``, ``profiles/default/``)
lives at the top of the repository, next to ``calib/``. When calib is imported from such a
source tree, that is the workflow. An installed wheel has no repository around it: its build
step (``setup.py``) copies the same files into ``calib/_workflow_files/``, and that copy is
used instead.

Functions
---------
workflow_root() -> Path
    The folder holding ``Snakefile``, ``workflow/``, ``config/`` and ``profiles/``.
snakefile(), configfile(), workflow_profile(), nominal_model() -> Path
    The files and folders in it that the command line (:mod:`calib.runtime.cli`) passes on.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "PACKAGE_COPY",
    "WORKFLOW_FILES",
    "configfile",
    "nominal_model",
    "snakefile",
    "workflow_dir",
    "workflow_profile",
    "workflow_root",
]

_PACKAGE = Path(__file__).resolve().parent
#: the copy of the workflow inside an installed package (made by setup.py's build_py)
PACKAGE_COPY = _PACKAGE / "_workflow_files"
#: what setup.py copies into PACKAGE_COPY, relative to the repository's top folder
WORKFLOW_FILES = (
    "Snakefile",
    "workflow",
    "config/config.yaml",
    "profiles/default",
    "raw/nominal.yaml",
    "requirements.txt",
)


def _is_workflow(folder: Path) -> bool:
    return (folder / "Snakefile").is_file() and (folder / "workflow").is_dir()


def workflow_root() -> Path:
    """The folder of the top-level Snakefile.

    The source tree calib was imported from, if it has a ``Snakefile`` next to ``calib/``;
    else the copy inside the installed package.

    Raises
    ------
    FileNotFoundError
        If neither is there (an installation made without the build step).
    """
    for folder in (_PACKAGE.parent, PACKAGE_COPY):
        if _is_workflow(folder):
            return folder
    raise FileNotFoundError(
        f"no Snakefile next to {_PACKAGE} nor in {PACKAGE_COPY}: calib was installed "
        "without its workflow files (build it with setup.py's build_py)"
    )


def workflow_dir() -> Path:
    """:func:`workflow_root`, or the source tree's top folder if there is no workflow at all.

    For paths computed when a module is imported (the campaign schema): a missing workflow
    then shows as a missing file when it is read, not as an import that fails.
    """
    try:
        return workflow_root()
    except FileNotFoundError:
        return _PACKAGE.parent


def snakefile() -> Path:
    """The top-level Snakefile."""
    return workflow_root() / "Snakefile"


def configfile() -> Path:
    """The workflow's default settings, ``config/config.yaml``."""
    return workflow_root() / "config" / "config.yaml"


def workflow_profile() -> Path:
    """The workflow's Snakemake profile, ``profiles/default``."""
    return workflow_root() / "profiles" / "default"


def nominal_model() -> Path:
    """The nominal model of the robot, ``raw/nominal.yaml`` (the simulator's default)."""
    return workflow_root() / "raw" / "nominal.yaml"
