#!/usr/bin/env bash
# Set up .venv (first time only), run the workflow on the fixture campaign raw/fixture,
# and print where its report is.   Usage: bash scripts/setup_and_run.sh [snakemake args…]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

"$VENV_PY" -m snakemake --cores all --config campaign=raw/fixture "$@"
echo
echo "report:    $ROOT/reports/fixture/report.html"
echo "recording: $ROOT/reports/fixture/campaign.rrd   (open with: .venv/bin/rerun reports/fixture/campaign.rrd)"
