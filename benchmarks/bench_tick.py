"""Control-tick benchmark of the example projects (same cases as ``itasc-studio bench``).

Run: ``.venv/bin/python benchmarks/bench_tick.py [--json FILE]``.
"""

from __future__ import annotations

import sys

from studio.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
