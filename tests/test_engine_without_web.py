"""The engine works without the web stack (the ``web`` extra).

``import studio`` (every module of the package), a headless ``itasc-studio run`` and
``itasc-studio validate`` run in a Python process in which the web packages cannot be
imported: its prelude puts a finder first on ``sys.meta_path`` that raises
``ModuleNotFoundError`` for them, exactly what an environment without the extra raises.
And the lock's resolution without extras and dev groups (``uv export --frozen --no-dev``)
holds none of them, so ``uv sync --frozen --no-dev`` installs none.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the packages of the ``web`` extra (import names) and what they bring (starlette)
WEB_MODULES = (
    "fastapi", "starlette", "uvicorn", "viser", "websockets", "msgspec", "httpx",
    "multipart", "python_multipart",
)
#: the distributions that must not be in the engine's own resolution
WEB_DISTRIBUTIONS = {"fastapi", "uvicorn", "viser"}

PRELUDE = textwrap.dedent(
    f"""
    import importlib.abc, json, sys

    BLOCKED = {set(WEB_MODULES)!r}

    class NoWeb(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, NoWeb())
    for name in BLOCKED:
        sys.modules.pop(name, None)
        try:
            __import__(name)
        except ModuleNotFoundError:
            pass
        else:
            raise SystemExit(f"the prelude failed to block {{name}}")

    def loaded_web():
        return sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
    """
)


def run_without_web(body: str) -> subprocess.CompletedProcess[str]:
    """Run ``body`` after the prelude in a fresh interpreter (in the repository's root)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-c", PRELUDE + textwrap.dedent(body)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=False,
    )


def last_json(output: str) -> dict[str, object]:
    """The JSON object on the last line of ``output``."""
    return json.loads(output.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_every_engine_module_imports_without_web() -> None:
    result = run_without_web(
        """
        import importlib, pkgutil
        import studio
        names = [m.name for m in pkgutil.walk_packages(studio.__path__, "studio.")]
        for name in names:
            importlib.import_module(name)
        print(json.dumps({"modules": names, "web": loaded_web()}))
        """
    )
    assert result.returncode == 0, result.stderr
    found = last_json(result.stdout)
    assert found["web"] == []
    modules = found["modules"]
    assert isinstance(modules, list)
    for name in ("studio.application", "studio.cli", "studio.run", "studio.project.io",
                 "studio.skills.project", "studio.estimation.estimator"):
        assert name in modules


def test_headless_run_without_web(tmp_path: Path) -> None:
    report = tmp_path / "report.json"
    result = run_without_web(
        f"""
        from studio.cli import main
        code = main(["run", "projects/laser_tracing", "--duration", "0.2", "--quiet",
                     "--event", "0.1:e_next", "--out", {str(report)!r}])
        print(json.dumps({{"code": code, "web": loaded_web()}}))
        """
    )
    assert result.returncode == 0, result.stderr
    found = last_json(result.stdout)
    assert found == {"code": 0, "web": []}
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["project"] == "laser_tracing"
    assert data["steps"] == 100 and data["finite"] is True
    # the skills ran too: e_next at 0.1 s moved the composite task on
    assert any(entry["trigger"] == "e_next" for entry in data["fsm_trace"])
    assert data["tasks"]["CC_LaserOnTable"]["max_error"] < 1e-3


def test_validate_without_web() -> None:
    projects = sorted(path.parent.name for path in (ROOT / "projects").glob("*/project.yaml"))
    assert projects
    result = run_without_web(
        f"""
        from studio.cli import main
        codes = {{name: main(["validate", "projects/" + name]) for name in {projects!r}}}
        print(json.dumps({{"codes": codes, "web": loaded_web()}}))
        """
    )
    assert result.returncode == 0, result.stderr
    found = last_json(result.stdout)
    assert found == {"codes": dict.fromkeys(projects, 0), "web": []}
    for name in projects:
        assert f"projects/{name}: valid" in result.stdout


def test_the_blocker_blocks() -> None:
    """The prelude really hides the web packages (else the tests above prove nothing)."""
    result = run_without_web(
        """
        try:
            import fastapi
        except ModuleNotFoundError as error:
            print(json.dumps({"blocked": error.name}))
        """
    )
    assert result.returncode == 0, result.stderr
    assert last_json(result.stdout) == {"blocked": "fastapi"}


def locked_distributions(*arguments: str) -> set[str]:
    """Normalised names of the distributions ``uv export --frozen`` resolves from uv.lock."""
    uv = os.environ.get("UV") or shutil.which("uv")
    if uv is None:
        pytest.skip("uv is not on PATH (scripts/bootstrap.sh exports it as $UV)")
    result = subprocess.run(
        [uv, "export", "--frozen", "--no-emit-project", "--no-hashes", *arguments],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=False,
    )
    assert result.returncode == 0, result.stderr
    names = set()
    for line in result.stdout.splitlines():
        match = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==", line)
        if match:
            names.add(re.sub(r"[-_.]+", "-", match.group(1)).lower())
    return names


def test_the_lock_without_extras_has_no_web_packages() -> None:
    engine = locked_distributions("--no-dev")
    # the engine's own dependencies are there (so the parse found the packages) ...
    assert {"pin", "numpy", "scipy", "osqp", "pydantic", "lupa"} <= engine
    # ... and no web package
    assert engine & WEB_DISTRIBUTIONS == set()
    # whereas the web extra brings them (so the check above could fail)
    assert locked_distributions("--no-dev", "--extra", "web") >= WEB_DISTRIBUTIONS
