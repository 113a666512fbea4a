"""Build step of the wheel (everything else is in pyproject.toml).

The workflow (Snakefile, workflow/, config/config.yaml, profiles/default/, and the nominal model
raw/nominal.yaml the simulator defaults to) stays at the top of the repository; build_py copies it
into calib/_workflow_files/ of the build folder, where calib.workflow_files finds it in an installed
package. The repository itself is not changed.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
# keep in step with calib.workflow_files.WORKFLOW_FILES
WORKFLOW_FILES = (
    "Snakefile",
    "workflow",
    "config/config.yaml",
    "profiles/default",
    "raw/nominal.yaml",
    "requirements.txt",
)
_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", ".snakemake")


class BuildPyWithWorkflow(build_py):
    """build_py, plus a copy of the workflow files into calib/_workflow_files/."""

    def run(self):
        super().run()
        target = Path(self.build_lib, "calib", "_workflow_files")
        if target.exists():
            shutil.rmtree(target)
        for name in WORKFLOW_FILES:
            source, dest = ROOT / name, target / name
            if not source.exists():
                raise FileNotFoundError(f"{source}: a workflow file the package needs is missing")
            dest.parent.mkdir(parents=True, exist_ok=True)
            if source.is_dir():
                shutil.copytree(source, dest, ignore=_IGNORE)
            else:
                shutil.copy2(source, dest)


setup(cmdclass={"build_py": BuildPyWithWorkflow})
