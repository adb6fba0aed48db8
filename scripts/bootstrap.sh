#!/usr/bin/env bash
# Shared set-up used by scripts/run and scripts/test: creates .venv inside the project and
# installs the project with the requested extras. Re-running is cheap: the install is
# skipped while pyproject.toml and the requested extras are unchanged.
#
# usage: source scripts/bootstrap.sh [EXTRAS]   (EXTRAS such as "test" or "test,bench")
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
EXTRAS="${1:-}"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
    echo "[setup] creating virtual environment in .venv"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
fi

stamp="$VENV/.installed-$(cat "$ROOT/pyproject.toml" | sha256sum | cut -c1-16)-${EXTRAS//,/_}"
if [ ! -f "$stamp" ]; then
    echo "[setup] installing itasc-studio${EXTRAS:+[$EXTRAS]} into .venv (first run takes a few minutes)"
    spec="$ROOT"
    [ -n "$EXTRAS" ] && spec="$ROOT[$EXTRAS]"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -e "$spec"
    rm -f "$VENV"/.installed-*
    touch "$stamp"
fi

export PATH="$VENV/bin:$PATH"
