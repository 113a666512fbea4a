#!/usr/bin/env bash
# Set up .venv if needed, run the workflow on the fixture and check its recording, check the
# code's format, lint and types, build and install the wheel, then run pytest.
# Exits non-zero if anything fails (pytest's "no tests collected", status 5, included).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

echo "== workflow on raw/fixture" >&2
"$VENV_PY" -m snakemake --cores all --logger medrue --config campaign=raw/fixture
echo "== snakemake --lint" >&2
"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture --lint
echo "== rerun rrd verify (the recording)" >&2
"$VENV/bin/rerun" rrd verify reports/fixture/campaign.rrd
echo "== the report in headless Chromium (offline, summary on the first screen, PDF, screenshots)" >&2
bash scripts/browser_check.sh reports/fixture/report.html

echo "== ruff format --check" >&2
"$VENV/bin/ruff" format --check .
echo "== ruff check" >&2
"$VENV/bin/ruff" check .

# The wheel, built from the files of the checkout (tracked or new, not ignored) in a scratch
# copy, so that no build/ of an earlier build can slip old modules in; installed without its
# dependencies into a scratch venv that borrows .venv's (after its own site-packages, so calib
# is the wheel's); then `medrue check` runs from it, away from the checkout.
echo "== packaging: build the wheel, install it, medrue check raw/fixture from it" >&2
start=$SECONDS
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
mkdir "$scratch/src"
"$VENV_PY" - "$scratch/src" <<'PY'
import shutil, subprocess, sys
from pathlib import Path
listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                        capture_output=True, check=True).stdout.decode().split("\0")
for name in listed:
    if name and Path(name).is_file():  # (not a tracked file deleted in the work tree)
        Path(sys.argv[1], name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(name, Path(sys.argv[1], name))
PY
"$VENV_PY" -m pip wheel --quiet --no-deps --no-build-isolation "$scratch/src" -w "$scratch/dist"
"$VENV_PY" -m venv --without-pip "$scratch/venv"
"$VENV_PY" -m pip --python "$scratch/venv/bin/python" install --quiet --no-deps "$scratch"/dist/*.whl
"$scratch/venv/bin/python" - "$("$VENV_PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" <<'PY'
import sys, sysconfig
from pathlib import Path
Path(sysconfig.get_paths()["purelib"], "_medrue_deps.pth").write_text(sys.argv[1] + "\n")
PY
(
    cd "$scratch"
    "$scratch/venv/bin/python" -c '
import sys
from pathlib import Path
import calib, calib._workflow as w
home = Path(sys.prefix).resolve()
assert home in Path(calib.__file__).resolve().parents, f"calib imported from {calib.__file__}, not the wheel"
assert w.workflow_root() == w.PACKAGE_COPY, f"the workflow is {w.workflow_root()}, not the copy in the wheel"
'
    out="$("$scratch/venv/bin/medrue" check "$ROOT/raw/fixture")"
    [ "$out" = "$ROOT/raw/fixture: no problems found" ] || { echo "error: medrue check from the wheel: $out" >&2; exit 1; }
)
echo "   (wheel built, installed and run in $((SECONDS - start)) s)" >&2

# Last before pytest: the type check (calib; settings in pyproject.toml).
echo "== mypy" >&2
"$VENV/bin/mypy"

# Two workers (pytest-xdist), each test file on one of them: a file's module fixtures (a
# finished workflow run, a started SLURM cluster) are made once; about 1.6× faster on 2 cores.
echo "== pytest (2 workers)" >&2
status=0
"$VENV_PY" -m pytest -n 2 --dist loadfile "$@" || status=$?
if [ "$status" -ne 0 ]; then
    [ "$status" -eq 5 ] && echo "error: pytest collected no tests" >&2
    exit "$status"
fi
