"""Issue 15 re-probed on the routes that came after it: replay and recordings, sweeps, joint
weights. Each hostile request is a 4xx with the usual error body; nothing is written outside
the project; the server answers afterwards."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from fuzz_helpers import digest
from hostile import deep_json
from test_rows import assert_refused

from backend.routes import replay

RECORDING = {"format": "itasc-recording", "version": 1, "project": "x", "rate_hz": 500.0,
             "frames": [], "events": []}
FRAME = {"t": 0.0, "steps": 0, "state": "running", "fsm": [], "q": [0.0], "qdot": [0.0],
         "tasks": [], "features": {}, "frame_poses": {}, "link_poses": {},
         "desired_o1_poses": {}, "laser_beams": {}, "traced_points": {}, "desired_points": {}}

#: Recordings that are JSON but not recordings, each in another way.
HOSTILE_RECORDINGS: dict[str, str] = {
    "a list": "[1, 2]",
    "rate 1e400 (an int beyond a float)": json.dumps({**RECORDING, "rate_hz": 10**400}),
    "rate NaN": json.dumps({**RECORDING, "rate_hz": float("nan")}),
    "link poses a list": json.dumps({**RECORDING, "frames": [{**FRAME, "link_poses": []}]}),
    "frames a string": json.dumps({**RECORDING, "frames": "abc"}),
    "a pose of 3 numbers": json.dumps(
        {**RECORDING, "frames": [{**FRAME, "frame_poses": {"f": [1, 2, 3]}}]}),
    "t infinite": json.dumps({**RECORDING, "frames": [{**FRAME, "t": float("inf")}]}),
    "steps a 5000-digit int": json.dumps({**RECORDING, "frames": [{**FRAME, "steps": 10**4000}]}),
}


def test_hostile_recordings_are_422_by_import_and_open(
    client: TestClient, project_dir: Path
) -> None:
    """All cases on one session (a session costs seconds to open; the cases do not)."""
    headers = {"Content-Type": "application/json"}
    (project_dir / "recordings").mkdir(exist_ok=True)
    for case, text in HOSTILE_RECORDINGS.items():
        answer = client.post("/api/replay/import", content=text, headers=headers)
        assert answer.status_code == 422, case
        assert_refused(answer, 422)
        (project_dir / "recordings" / "bad.json.gz").write_bytes(gzip.compress(text.encode()))
        assert_refused(client.post("/api/replay/open", json={"name": "bad"}), 422)
        assert client.get("/api/replay/export").is_success  # the live recording is shown


def test_damaged_recording_files_are_422(
    client: TestClient, project_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Not gzip, cut short, JSON 100k deep, a gzip bomb (3 MB of zeros over a 1 MB limit)."""
    monkeypatch.setattr(replay, "MAX_RECORDING_BYTES", 1 << 20)
    (project_dir / "recordings").mkdir(exist_ok=True)
    for content in (b"not gzip at all", gzip.compress(b"{}")[:-6],
                    gzip.compress(deep_json().encode()), gzip.compress(b"\x00" * (3 << 20))):
        (project_dir / "recordings" / "bad.json.gz").write_bytes(content)
        message = assert_refused(client.post("/api/replay/open", json={"name": "bad"}), 422)
        assert message.startswith("recordings/bad.json.gz: ")


def test_recording_names_stay_in_the_recordings_folder(
    client: TestClient, project_dir: Path
) -> None:
    before = digest(project_dir.parent)
    for name in ("../x", "a/b", "/etc/passwd", "x\x00y", "..\\x", "", "x" * 81):
        for route in ("/api/replay/save", "/api/replay/open"):
            assert_refused(client.post(route, json={"name": name}), 422)
    assert digest(project_dir.parent) == before


def test_a_sweep_range_of_a_billion_values_is_refused(client: TestClient) -> None:
    answer = client.post("/api/sweeps", json={"params": ["CC_TraceLine.kp=0:1:1000000000"]})
    message = assert_refused(answer, 422)
    assert "at most 10000 values, got n = 1000000000" in message


def test_joint_weights_are_bounded(client: TestClient) -> None:
    route = "/api/scene/robots/Robot/joint-weights"
    assert_refused(client.put(route, json={"weights": [1.0] * 5000}), 422)
    assert_refused(client.put(route, json={"weights": {f"j{i}": 1.0 for i in range(5000)}}), 422)
    assert_refused(client.put(route, json={"weights": 1e300}), 422)
    assert client.get(route).is_success


def test_a_large_project_file_is_parsed_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """A file above the indentation probe's size is not dumped again for each indentation
    (each dump costs as much as the parse: a large file saved over the API made every
    later load and save several times slower)."""
    from studio.project import yaml_io

    dumps: list[object] = []
    monkeypatch.setattr(yaml_io, "dump_yaml", lambda *args: dumps.append(args) or "")
    small = "name: x\nrobots: []\n"
    assert yaml_io.load_yaml_text(small, "p.yaml")[1] == yaml_io.INDENTATIONS[0]
    assert dumps  # a small file is probed
    dumps.clear()
    large = small + "".join(f"# {'c' * 70}\n" for _ in range(1000))
    assert len(large) > yaml_io.INDENT_PROBE_BYTES
    assert yaml_io.load_yaml_text(large, "p.yaml")[1] == yaml_io.INDENTATIONS[0]
    assert dumps == []
