"""What a SLURM client on the machine costs a local ``snakemake -n`` of the fixture (a script, not a test).

    .venv/bin/python bench/bench_slurm_probe.py [--repeat 3]

Side by side, best of ``--repeat``, wall clock and CPU, in a fresh copy of the project:

- the project's environment (requirements.lock: no SLURM executor plugin), and an environment
  with the plugin on top (requirements-cluster.lock, as ``pip install .[cluster]`` gives);
- with no SLURM client configuration, and with one whose controller is not reachable
  (``SLURM_CONF`` naming a slurm.conf of a controller on a closed port): the machine of a user
  with a SLURM client set up for a cluster that is down, or a test cluster left behind.

The plugin asks ``scontrol show config`` when it is loaded, at every Snakemake start; with a
configured client and no controller, scontrol retries for ~9 s. Without the plugin nothing
asks. Needs SLURM's client commands (``apt-get install slurm-client``); without ``scontrol``
the configured rows are the unconfigured ones and the table says so.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.support.slurm import plugin_environment  # noqa: E402
from tests.support.workflow import make_project  # noqa: E402

#: a controller nobody listens for (a closed port on this machine)
UNREACHABLE = "ClusterName=bench\nSlurmctldHost=localhost(127.0.0.1)\nSlurmctldPort=6999\n"


def timed(python: Path, project: Path, env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``snakemake -n`` of the project's fixture."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [str(python), "-m", "snakemake", "-n", "--config", "campaign=raw/fixture"],
        cwd=project,
        env=env,
        check=True,
        capture_output=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    client = shutil.which("scontrol") is not None
    with tempfile.TemporaryDirectory(prefix="bench_slurm_probe_") as tmp:
        project = make_project(Path(tmp) / "project")
        conf = Path(tmp) / "slurm.conf"
        conf.write_text(UNREACHABLE)
        pythons = {
            "project environment (no plugin)": Path(sys.executable),
            "with the SLURM plugin": plugin_environment(Path(tmp) / "venv"),
        }
        base = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SLURM_CONF")}
        configs = {"no SLURM client config": base, "client, controller down": {**base, "SLURM_CONF": str(conf)}}
        print(f"snakemake -n of the fixture, best of {args.repeat} (wall s / CPU s); scontrol installed: {client}")
        print(f"{'':34}" + "".join(f"{name:>28}" for name in configs))
        for label, python in pythons.items():
            timed(python, project, base)  # the parse cache and the code versions, made once
            cells = []
            for env in configs.values():
                runs = [timed(python, project, env) for _ in range(args.repeat)]
                wall, cpu = min(runs)
                cells.append(f"{wall:6.1f} / {cpu:4.1f}")
            print(f"{label:34}" + "".join(f"{c:>28}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
