"""The README's Python example runs as it is and does what it says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_example_runs() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    assert blocks, "the README has a Python example"
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    app = namespace["app"]
    error = app.ccs["CC_TraceLine"].error  # type: ignore[attr-defined]
    assert np.linalg.norm(error) < 1e-3
