"""`itasc-studio serve` without the `web` extra says which extra to install."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# A Python prelude in which the web studio's packages cannot be imported, as in an
# environment installed without the `web` extra.
BLOCK_WEB = textwrap.dedent(
    """
    import importlib.abc, sys
    class BlockWeb(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {"fastapi", "uvicorn", "viser"}:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None
    sys.meta_path.insert(0, BlockWeb())
    from studio.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def _itasc_studio_without_web(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", BLOCK_WEB, *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)


def test_serve_without_the_web_extra_names_the_extra() -> None:
    done = _itasc_studio_without_web("serve", "projects/trace_line")
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert "install the `web` extra" in done.stderr
    assert "fastapi" in done.stderr and "uvicorn" in done.stderr and "viser" in done.stderr


def test_bench_live_without_the_web_extra_names_the_extra() -> None:
    done = _itasc_studio_without_web("bench-live", "projects/trace_line", "--duration", "1")
    assert done.returncode == 1
    assert "install the `web` extra" in done.stderr
