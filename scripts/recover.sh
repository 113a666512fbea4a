#!/usr/bin/env bash
# After a kill -9 or a power cut: remove snakemake's stale lock, then run again. The jobs that
# were running are re-run (the default profile sets rerun-incomplete; outputs are written
# atomically, so none is half-written), outputs made from changed data are removed, and the
# results are the same as those of an uninterrupted run.
#   Usage: bash scripts/recover.sh [snakemake args…]     e.g. --config campaign=/path/to/folder
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
"$VENV_PY" -m snakemake --unlock "$@" >/dev/null
# what the killed run left: half-written temporary files, outputs of changed data
"$VENV_PY" -m calib.runtime.stale
exec "$VENV_PY" -m snakemake --cores all "$@"
