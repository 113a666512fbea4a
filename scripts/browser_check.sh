#!/usr/bin/env bash
# Open a campaign's HTML report in a real browser (Debian's headless Chromium, driven by
# Playwright) and check it: offline, no console errors, the certificate summary on the first
# screen, every plotly figure drawn; and printed (A4): the PDF's page count, the report ID and
# "page x of y" on every page, the certificate on page 1, no plotly toolbar; writes report.pdf
# and screenshots/ next to the report.  Installs Chromium first when it is missing (apt-get; CI runs as root).
#   Usage: bash scripts/browser_check.sh [reports/<campaign>/report.html] [--min-pages N] [--max-pages N]
# The arguments go to scripts/browser_check.py (see its --help). Exit status 0 when every check passes.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

CHROMIUM=/usr/bin/chromium
if [ ! -x "$CHROMIUM" ]; then
    echo "installing Debian's chromium (apt-get install chromium) ..." >&2
    start=$SECONDS
    log="$(mktemp)"
    # one apt-get at a time: CI's SLURM test installs slurm-wlm meanwhile (scripts/slurm_cluster.sh
    # takes the same lock), and a second apt-get fails at once on dpkg's lock
    apt_get() { flock -w 900 /var/lock/medrue-apt-get.lock apt-get -o DPkg::Lock::Timeout=600 "$@"; }
    install() { DEBIAN_FRONTEND=noninteractive apt_get install -y -q --no-install-recommends chromium >>"$log" 2>&1; }
    # The package lists may be missing or stale on a new machine: update them only when needed.
    if ! install; then
        echo "  apt-get install failed; running apt-get update and trying again" >&2
        if ! { DEBIAN_FRONTEND=noninteractive apt_get update -q >>"$log" 2>&1 && install; }; then
            cat "$log" >&2
            echo "error: could not install chromium with apt-get (output above)" >&2
            exit 1
        fi
    fi
    rm -f "$log"
    echo "installed $("$CHROMIUM" --version 2>/dev/null || echo chromium) in $((SECONDS - start)) s" >&2
fi

exec "$VENV_PY" "$ROOT/scripts/browser_check.py" --chromium "$CHROMIUM" "$@"
