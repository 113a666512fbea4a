#!/usr/bin/env bash
# Set up .venv if needed, run the workflow on the fixture, check its recording, run pytest.
# Exits non-zero if anything fails (pytest's "no tests collected", status 5, included).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

echo "== workflow on raw/fixture" >&2
"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture
"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture --lint
"$VENV/bin/rerun" rrd verify reports/fixture/campaign.rrd

echo "== pytest" >&2
status=0
"$VENV_PY" -m pytest "$@" || status=$?
if [ "$status" -ne 0 ]; then
    [ "$status" -eq 5 ] && echo "error: pytest collected no tests" >&2
    exit "$status"
fi
