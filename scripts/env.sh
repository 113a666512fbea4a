# Sourced by setup_and_run.sh and test.sh: make .venv (Python >= 3.11) with the locked
# environment (requirements.lock: every package, transitive ones too, pinned exactly; the
# direct dependencies are requirements.txt), unless it is already there with exactly that lock;
# then install the project itself into it, editable (the `medrue` command, calib imported from
# this checkout), unless it is already, from this checkout and with this packaging.
# Afterwards: $VENV_PY is the environment's python, and .venv/bin is first on PATH.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PYTHON="${PYTHON:-python3}"
VENV="$ROOT/.venv"
VENV_PY="$VENV/bin/python"
STAMP="$VENV/.requirements.sha256"
PROJECT_STAMP="$VENV/.project.sha256"

if ! command -v "$PYTHON" >/dev/null 2>&1; then
    echo "error: $PYTHON not found; install Python 3.11 or newer (or set PYTHON=/path/to/python3)" >&2
    exit 1
fi
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
    echo "error: $("$PYTHON" -V 2>&1) is too old; the pinned packages need Python 3.11 or newer" >&2
    exit 1
fi

# requirements.lock pins every package; a copy of the scripts without it (only requirements.txt
# next to them) installs the direct pins instead.
REQUIREMENTS=requirements.lock
[ -f "$REQUIREMENTS" ] || REQUIREMENTS=requirements.txt
want="$("$PYTHON" -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$REQUIREMENTS")"
if [ -x "$VENV_PY" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ]; then
    :  # up to date
else
    if [ ! -x "$VENV_PY" ]; then
        echo "creating $VENV" >&2
        if ! "$PYTHON" -m venv "$VENV" 2>/dev/null; then
            # Debian's python3 without python3-venv has no ensurepip: make the venv without
            # pip and install into it with the system's pip, if there is one.
            rm -rf "$VENV"
            "$PYTHON" -m venv --without-pip "$VENV"
            if ! "$PYTHON" -m pip --version >/dev/null 2>&1; then
                echo "error: cannot create a virtual environment with pip; install python3-venv" \
                     "(apt-get install python3-venv) or python3-pip" >&2
                exit 1
            fi
            "$PYTHON" -m pip --python "$VENV_PY" install --quiet pip
        fi
    fi
    # One line per package as pip takes it, instead of minutes of silence ("Collecting" from an
    # index, "Processing" from a local wheel); pip's own output goes to a log, shown (its end) if
    # it fails.
    n="$(grep -cvE '^[[:space:]]*(#|$)' "$REQUIREMENTS")"
    log="$VENV/pip-install.log"
    echo "installing the $n pinned packages of $REQUIREMENTS into $VENV (first time: a few minutes)" >&2
    if ! "$VENV_PY" -m pip install --disable-pip-version-check --progress-bar off -r "$REQUIREMENTS" 2>&1 \
            | tee "$log" \
            | awk -v n="$n" '/^Collecting /{k++; printf "  [%d/%d] %s\n", k, n, $2 > "/dev/stderr"; fflush("/dev/stderr")}
                             /^Processing /{k++; w=$2; sub(".*/", "", w); printf "  [%d/%d] %s\n", k, n, w > "/dev/stderr"; fflush("/dev/stderr")}
                             /^Installing collected/{print "  unpacking and installing them ..." > "/dev/stderr"}'; then
        echo "error: pip could not install $REQUIREMENTS; the end of its output ($log):" >&2
        tail -n 20 "$log" >&2
        exit 1
    fi
    echo "$want" > "$STAMP"
fi

# The project (its dependencies are all in the lock), built with the lock's setuptools and
# wheel; an editable install finds the workflow in this checkout (setup.py copies it into
# wheels only). A copy of the scripts without pyproject.toml has no project to install.
if [ -f pyproject.toml ]; then
    want_project="$("$PYTHON" -c '
import hashlib, sys
digest = hashlib.sha256(sys.argv[1].encode())
for name in sys.argv[2:]:
    digest.update(open(name, "rb").read())
print(digest.hexdigest())' "$ROOT" pyproject.toml setup.py)"
    if [ ! -f "$PROJECT_STAMP" ] || [ "$(cat "$PROJECT_STAMP")" != "$want_project" ]; then
        echo "installing the project (editable) into $VENV" >&2
        # compat mode: the checkout's root on sys.path, so that Snakemake finds the logger plugin
        # (snakemake_logger_plugin_medrue, looked up by module name) from any folder
        "$VENV_PY" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
            --config-settings editable_mode=compat -e "$ROOT"
        echo "$want_project" > "$PROJECT_STAMP"
    fi
fi
export PATH="$VENV/bin:$PATH"
