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
BESIDE_PID=""
on_exit() {
    # a run stopped early (a failed step, the time cap) stops the checks beside pytest too
    if [ -n "$BESIDE_PID" ] && kill -0 "$BESIDE_PID" 2>/dev/null; then
        pkill -TERM -P "$BESIDE_PID" 2>/dev/null || true
        kill "$BESIDE_PID" 2>/dev/null || true
    fi
    times_table
}
trap on_exit EXIT

step "workflow on raw/fixture"
"$VENV_PY" -m snakemake --cores all --logger medrue --config campaign=raw/fixture
step "snakemake --lint"
"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture --lint
step "rerun rrd verify (the recording)"
"$VENV/bin/rerun" rrd verify reports/fixture/campaign.rrd
step "ruff format --check"
"$VENV/bin/ruff" format --check .
step "ruff check"
"$VENV/bin/ruff" check .

# Beside pytest, one after the other: the checks that need one core at most and wait on
# Chromium, pip and the disk much of the time. pytest's two workers leave about a fifth of the
# machine idle (the SLURM test waits on its cluster), which these fill: in sequence before
# pytest they took 85 s of the run's 19 minutes. Their output is printed after pytest's, and
# any failure fails the run.
#   - the report in headless Chromium (offline, the summary on the first screen, the PDF,
#     screenshots);
#   - the installed command as users get it: the wheel, and a plain `pip install -e .`, each
#     in a scratch venv, `medrue run` on a copy of the fixture from an empty folder, the
#     checkout's numbers;
#   - the type check (calib; settings in pyproject.toml).
BESIDE="$(mktemp -d)"
beside() {  # $1: the step's name, the rest: its command
    local name=$1 start=$SECONDS rc=0
    shift
    echo "== $name (beside pytest)" >> "$BESIDE/out"
    "$@" >> "$BESIDE/out" 2>&1 || rc=$?
    echo "$name (beside pytest)|$((SECONDS - start))" >> "$BESIDE/times"
    [ "$rc" -eq 0 ] || echo "$name: failed (status $rc)" >> "$BESIDE/failed"
}
(
    beside "the report in headless Chromium (offline, summary on the first screen, PDF, screenshots)" \
        bash scripts/browser_check.sh reports/fixture/report.html --max-pages 10
    beside "packaging: the wheel and pip install -e ., each running the fixture from an empty folder" \
        bash scripts/install_check.sh
    beside "mypy" "$VENV/bin/mypy"
) &
BESIDE_PID=$!
beside_report() {  # wait for the checks beside pytest, print what they printed, their times
    wait "$BESIDE_PID" || true
    cat "$BESIDE/out" >&2
    while IFS= read -r line; do TIMES+=("$line"); done < "$BESIDE/times"
    BESIDE_PID=""
    if [ -s "$BESIDE/failed" ]; then
        cat "$BESIDE/failed" >&2
        return 1
    fi
}

# Two workers (pytest-xdist), each test file on one of them (a file's module fixtures, a
# finished workflow run or a started SLURM cluster, are made once), the longest files first
# (tests/conftest.py, LONGEST_FIRST; --no-loadscope-reorder keeps that order instead of xdist's
# by number of tests), so that no long file runs alone at the end. A third worker was slower:
# the suite is CPU-bound (1,030 s against 920 s), the SLURM test's waiting notwithstanding.
step "pytest (2 workers)"
status=0
"$VENV_PY" -m pytest -n 2 --dist loadfile --no-loadscope-reorder --durations=40 "$@" || status=$?
step "waiting for the checks beside pytest"
beside_report || { [ "$status" -ne 0 ] || status=1; }
if [ "$status" -ne 0 ]; then
    [ "$status" -eq 5 ] && echo "error: pytest collected no tests" >&2
    exit "$status"
fi
