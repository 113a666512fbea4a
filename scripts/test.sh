#!/usr/bin/env bash
# Set up .venv if needed, run the workflow on the fixture and check its recording, check the
# code's format, lint and types, build and install the wheel, then run pytest.
# Exits non-zero if anything fails (pytest's "no tests collected", status 5, included).
set -euo pipefail
T0=$SECONDS
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
# How long each step took, printed as a table at the end (and when a step fails).
TIMES=("set-up (scripts/env.sh)|$((SECONDS - T0))")
STEP_NAME="" STEP_START=$SECONDS
step() {
    [ -n "$STEP_NAME" ] && TIMES+=("$STEP_NAME|$((SECONDS - STEP_START))")
    STEP_NAME=$1 STEP_START=$SECONDS
    echo "== $1" >&2
}
times_table() {
    [ -n "$STEP_NAME" ] && TIMES+=("$STEP_NAME|$((SECONDS - STEP_START))")
    STEP_NAME=""
    echo "== time of each step (s)" >&2
    printf '%s\n' "${TIMES[@]}" "total|$((SECONDS - T0))" | awk -F'|' '{printf "  %-62s %5d\n", $1, $2}' >&2
}
trap times_table EXIT

step "workflow on raw/fixture"
"$VENV_PY" -m snakemake --cores all --logger medrue --config campaign=raw/fixture
step "snakemake --lint"
"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture --lint
step "rerun rrd verify (the recording)"
"$VENV/bin/rerun" rrd verify reports/fixture/campaign.rrd
step "the report in headless Chromium (offline, summary on the first screen, PDF, screenshots)"
bash scripts/browser_check.sh reports/fixture/report.html --max-pages 10

step "ruff format --check"
"$VENV/bin/ruff" format --check .
step "ruff check"
"$VENV/bin/ruff" check .

# The wheel, built from the files of the checkout (tracked or new, not ignored) in a scratch
# copy, so that no build/ of an earlier build can slip old modules in; installed without its
# dependencies into a scratch venv that borrows .venv's (after its own site-packages, so calib
# is the wheel's); then `medrue check` runs from it, away from the checkout.
step "packaging: build the wheel, install it, medrue check raw/fixture from it"
start=$SECONDS
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"; times_table' EXIT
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
step "mypy"
"$VENV/bin/mypy"

# Two workers (pytest-xdist), each test file on one of them: a file's module fixtures (a
# finished workflow run, a started SLURM cluster) are made once; about 1.6× faster on 2 cores.
step "pytest (2 workers)"
status=0
"$VENV_PY" -m pytest -n 2 --dist loadfile --durations=40 "$@" || status=$?
if [ "$status" -ne 0 ]; then
    [ "$status" -eq 5 ] && echo "error: pytest collected no tests" >&2
    exit "$status"
fi
