#!/usr/bin/env bash
# Shared set-up used by scripts/run, scripts/test and scripts/update-deps: the Python
# environment `.venv/` exactly as `uv.lock` pins it, and the browser studio (frontend/)
# built with npm from its own lock. Re-running is cheap: `uv sync` and the front-end build
# do nothing while nothing changed.
#
# usage: source scripts/bootstrap.sh [UV SYNC ARGUMENTS]
#   e.g. source scripts/bootstrap.sh --extra web --group test
#
# uv is taken from PATH, or installed once into .tools/ from PyPI (the version below) when
# it is missing. uv never downloads a Python: it uses python3 (or $PYTHON), >= 3.11.
# ITASC_CHECK_LOCK=1 (scripts/test) first checks that uv.lock matches pyproject.toml.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
UV_VERSION="0.13.15"
export PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1   # the browser tests use Debian's chromium
export UV_PYTHON_DOWNLOADS=never
# uv trusts the platform's certificate store (as pip and curl do), not only its own bundle
export UV_SYSTEM_CERTS="${UV_SYSTEM_CERTS:-1}"
export UV_PYTHON="${PYTHON:-python3}"

if command -v uv >/dev/null 2>&1; then
    UV="$(command -v uv)"
elif [ -x "$ROOT/.tools/bin/uv" ]; then
    UV="$ROOT/.tools/bin/uv"
else
    echo "[setup] installing uv $UV_VERSION into .tools/ (from PyPI)"
    "$UV_PYTHON" -m pip install --quiet --disable-pip-version-check \
        --target "$ROOT/.tools" "uv==$UV_VERSION"
    UV="$ROOT/.tools/bin/uv"
fi
export UV

# The lock must describe pyproject.toml: a dependency changed without `scripts/update-deps`
# (or `uv lock`) is caught here, before anything is installed from a stale lock.
check_lock() {
    if ! (cd "$ROOT" && "$UV" lock --check --quiet); then
        echo "[setup] uv.lock does not match pyproject.toml: run scripts/update-deps (or" \
             "'uv lock') and commit uv.lock with the change to pyproject.toml" >&2
        exit 1
    fi
}

[ "${ITASC_CHECK_LOCK:-0}" = "1" ] && check_lock

# `--frozen`: install exactly what uv.lock pins, never re-resolve.
(cd "$ROOT" && "$UV" sync --frozen --quiet "$@")
export VIRTUAL_ENV="$ROOT/.venv"
export PATH="$ROOT/.venv/bin:$PATH"

# The control tick's numba kernels (studio/kernels.py): compiled once per checkout, so that
# the first `serve` or test does not wait for the compiler (a minute or more on a loaded
# machine; numba caches them in studio/**/__pycache__). The stamp is the engine's sources.
compile_kernels() {
    local hash
    hash="$(cd "$ROOT" && find studio -name '*.py' -type f -print0 | sort -z \
        | xargs -0 sha256sum | sha256sum | cut -c1-16)"
    local stamp="$ROOT/.venv/.kernels-$hash"
    [ -f "$stamp" ] && return 0
    echo "[setup] compiling the control tick's kernels (numba, once per checkout)"
    (cd "$ROOT" && "$ROOT/.venv/bin/python" -m studio.kernels)
    rm -f "$ROOT"/.venv/.kernels-*
    touch "$stamp"
}
compile_kernels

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
