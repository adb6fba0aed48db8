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
export PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1   # the browser tests use Debian's chromium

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

# The browser studio (frontend/): `npm ci` and `npm run build` when its sources or the lock
# file changed since the last build (stamp in frontend/dist). Set ITASC_SKIP_FRONTEND=1 to
# skip it; without npm the studio serves a page saying how to build it.
build_frontend() {
    local dir="$ROOT/frontend"
    [ -f "$dir/package.json" ] || return 0
    [ "${ITASC_SKIP_FRONTEND:-0}" = "1" ] && return 0
    if ! command -v npm >/dev/null 2>&1; then
        echo "[setup] npm not found: the browser studio is not built (install Node.js 20+)" >&2
        return 0
    fi
    local hash
    hash="$(cd "$dir" && find src index.html package.json package-lock.json tsconfig.json \
        vite.config.ts -type f -print0 2>/dev/null | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-16)"
    if [ -f "$dir/dist/.built-$hash" ] && [ -f "$dir/dist/index.html" ]; then
        return 0
    fi
    echo "[setup] building the browser studio (frontend/: npm ci, npm run build)"
    local lock_hash
    lock_hash="$(sha256sum "$dir/package-lock.json" | cut -c1-16)"
    if [ ! -f "$dir/node_modules/.ci-$lock_hash" ]; then
        (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
        touch "$dir/node_modules/.ci-$lock_hash"
    fi
    (cd "$dir" && npm run --silent build)
    touch "$dir/dist/.built-$hash"
}
build_frontend
