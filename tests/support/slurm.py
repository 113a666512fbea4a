"""An environment with the SLURM executor plugin, on top of the one the tests run in.

The plugin is not in requirements.lock (a loaded plugin asks ``scontrol show config`` at every
Snakemake start, which waits ~9 s where a SLURM client has no reachable controller): the SLURM
test and the start-up benchmark install it here, into a venv of their own that sees every
package of this one.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

from tests.support.paths import ROOT

CLUSTER_LOCK = ROOT / "requirements-cluster.lock"


def plugin_environment(folder: Path) -> Path:
    """A venv in ``folder`` that sees this environment's packages, with the plugin on top; its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    python = folder / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # addsitedir, not a plain path line: this environment's own .pth files (the editable
    # project) apply there too
    base = sysconfig.get_paths()["purelib"]
    Path(purelib, "_medrue_base.pth").write_text(f"import site; site.addsitedir({base!r})\n")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--python", str(python)]
    subprocess.run([*pip, "install", "--quiet", "--no-deps", "-r", str(CLUSTER_LOCK)], check=True, timeout=600)
    return python
