# Sourced by scripts/pendant.sh and scripts/test.sh: creates .venv and installs the project.
# Usage: . scripts/setup-env.sh [extras]   (extras such as "test")
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    if ! "$PY" -m venv .venv 2>/dev/null; then
        # Debian's python3 ships venv/ensurepip separately (python3-venv)
        rm -rf .venv
        if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
            echo "installing python3-venv"
            DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
                python3-venv >/dev/null 2>&1 || {
                apt-get update >/dev/null 2>&1 &&
                DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
                    python3-venv >/dev/null; }
        fi
        "$PY" -m venv .venv || { echo "cannot create a venv: install python3-venv"; exit 1; }
    fi
fi
EXTRAS="${1:-}"
SPEC="."
[ -n "$EXTRAS" ] && SPEC=".[${EXTRAS}]"
STAMP=".venv/.installed-${EXTRAS:-base}"
# pyproject.toml newer: reinstall (pure Python: no compiler needed)
if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ]; then
    .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip >/dev/null 2>&1 || true
    .venv/bin/python -m pip install --quiet --disable-pip-version-check -e "$SPEC"
    touch "$STAMP"
fi
export PATH="$ROOT/.venv/bin:$PATH"
