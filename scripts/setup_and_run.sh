#!/usr/bin/env bash
# Set up .venv (first time only), run the workflow on the fixture campaign raw/fixture,
# and print where its report is.   Usage: bash scripts/setup_and_run.sh [snakemake args…]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

echo "== the workflow on the fixture campaign raw/fixture (one line per stage)" >&2
"$VENV_PY" -m snakemake --cores all --logger medrue --config campaign=raw/fixture "$@"
echo
echo "report:    $ROOT/reports/fixture/report.html   (open it in a browser; it works offline)"
echo "recording: $ROOT/reports/fixture/campaign.rrd   (open with: .venv/bin/rerun reports/fixture/campaign.rrd)"
