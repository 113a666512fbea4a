#!/usr/bin/env bash
# The installed command, as a user gets it, run on the fixture from an empty folder (after
# scripts/test.sh ran the checkout's workflow on raw/fixture: results/fixture/ is the reference):
#   1. the wheel, built from the checkout's files (tracked or new, not ignored) in a scratch
#      copy, so that no build/ of an earlier build can slip old modules in;
#   2. a plain `pip install -e .` (setuptools' default editable mode: an import hook, not a
#      path), the way Python developers install a package.
# Each goes into a scratch venv without its dependencies, borrowing .venv's (after its own
# site-packages, so calib is its own); then `medrue check` and `medrue run` on a copy of
# raw/fixture from an empty folder: the report must be written and every number must equal
# the checkout's (scripts/same_results.py).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV_PY="$ROOT/.venv/bin/python"
[ -d "$ROOT/results/fixture" ] || { echo "error: run the workflow on raw/fixture first (results/fixture/ is the reference)" >&2; exit 1; }
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
deps="$("$VENV_PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"

scratch_venv() {  # a venv at $1 that borrows .venv's packages
    "$VENV_PY" -m venv --without-pip "$1"
    "$1/bin/python" -c 'import sys, sysconfig; from pathlib import Path; Path(sysconfig.get_paths()["purelib"], "_medrue_deps.pth").write_text(sys.argv[1] + "\n")' "$deps"
}

run_fixture() {  # $1: the venv, $2: what it is (for messages)
    local venv=$1 what=$2 home="$scratch/home-${2// /-}"
    mkdir -p "$home/empty"
    cp -r "$ROOT/raw/fixture" "$home/fixture"
    (
        cd "$home/empty"
        "$venv/bin/python" -c '
import sys
from pathlib import Path
import calib, calib.workflow_files as w
want = Path(sys.argv[1]).resolve()
assert want in Path(calib.__file__).resolve().parents, f"calib imported from {calib.__file__}, not {want}"
' "$3"
        out="$("$venv/bin/medrue" check "$home/fixture")"
        [ "$out" = "$home/fixture: no problems found" ] || { echo "error: medrue check ($what): $out" >&2; exit 1; }
        if ! "$venv/bin/medrue" run "$home/fixture" > "$home/run.log" 2>&1; then
            echo "error: medrue run ($what) failed; its output:" >&2
            tail -n 30 "$home/run.log" >&2
            exit 1
        fi
        grep -q "^fixture: PASS" "$home/run.log" || { echo "error: medrue run ($what): no verdict line" >&2; tail -n 10 "$home/run.log" >&2; exit 1; }
        [ -s reports/fixture/report.html ] || { echo "error: medrue run ($what) wrote no report" >&2; exit 1; }
        "$VENV_PY" "$ROOT/scripts/same_results.py" "$ROOT/results/fixture" results/fixture \
            || { echo "error: medrue run ($what) gives other numbers than the checkout" >&2; exit 1; }
    )
    echo "   $what: medrue run on a copy of raw/fixture from an empty folder: the report, the checkout's numbers" >&2
}

# 1. the wheel
mkdir "$scratch/src"
( cd "$ROOT" && "$VENV_PY" - "$scratch/src" <<'PY'
import shutil, subprocess, sys
from pathlib import Path
listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                        capture_output=True, check=True).stdout.decode().split("\0")
for name in listed:
    if name and Path(name).is_file():  # (not a tracked file deleted in the work tree)
        Path(sys.argv[1], name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(name, Path(sys.argv[1], name))
PY
)
"$VENV_PY" -m pip wheel --quiet --no-deps --no-build-isolation "$scratch/src" -w "$scratch/dist"
scratch_venv "$scratch/wheel"
"$VENV_PY" -m pip --python "$scratch/wheel/bin/python" install --quiet --no-deps "$scratch"/dist/*.whl
( cd "$scratch" && "$scratch/wheel/bin/python" -c '
import calib.workflow_files as w
assert w.workflow_root() == w.PACKAGE_COPY, f"the workflow is {w.workflow_root()}, not the copy in the wheel"' )
run_fixture "$scratch/wheel" "the wheel" "$scratch/wheel"

# 2. pip install -e . (of the scratch copy: the checkout's own install is left alone)
scratch_venv "$scratch/editable"
"$VENV_PY" -m pip --python "$scratch/editable/bin/python" install --quiet --no-deps --no-build-isolation -e "$scratch/src"
run_fixture "$scratch/editable" "pip install -e ." "$scratch/src"
