"""``twin run --live`` / ``--connect``: bad endpoints are one line (exit 2), a live stream carries the recording.

The live test runs a headless Rerun gRPC server (``rerun --serve-grpc
--save FILE``, no display needed) that writes what it receives to a file,
streams a short run to it while also writing the usual recording, and
compares the two.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from twin.cli import main
from twin.errors import DataError, InputError, ParameterError
from twin.record import Recorder
from twin.record.live import native_viewer_binary
from twin.record.live import grpc_sink, spawn_viewer
from short_scenario import write_short

REPO = Path(__file__).resolve().parents[1]
SCENE = REPO / "mjcf" / "scene.xml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def short(tmp_path):
    return write_short(tmp_path)


@pytest.fixture()
def server(tmp_path):
    """A headless gRPC server saving what it receives: (url, saved file, process)."""
    binary = native_viewer_binary()
    if binary is None:
        pytest.skip("no rerun binary")
    port = free_port()
    saved = tmp_path / "received.rrd"
    proc = subprocess.Popen([binary, "--serve-grpc", "--port", str(port), "--save", str(saved)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.1)
    else:
        proc.kill()
        pytest.skip("rerun --serve-grpc did not start")
    yield url, saved, proc
    if proc.poll() is None:
        proc.terminate()
        proc.wait(timeout=10)


def stop(proc, saved):
    """Wait until the server's file stops growing, then stop the server."""
    size, stable = -1, 0
    for _ in range(100):
        now = saved.stat().st_size if saved.exists() else 0
        stable = stable + 1 if now == size and now > 0 else 0
        if stable >= 5:
            break
        size = now
        time.sleep(0.1)
    proc.terminate()
    proc.wait(timeout=10)


def data(path):
    """Temporal row count and static-ness per entity, the properties chunk left out."""
    rows = defaultdict(int)
    static = set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the server's file has no footer: read by a whole-file scan
        chunks = RrdReader(path).stream().to_chunks()
    for chunk in chunks:
        if chunk.entity_path == "/__properties":
            continue
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            rows[chunk.entity_path] += chunk.num_rows
    return dict(rows), static


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("url, message", [
    ("nonsense", "is not a Rerun gRPC URL"),
    ("http://127.0.0.1:9876/proxy", "is not a Rerun gRPC URL"),
    ("rerun+http://127.0.0.1:9876/elsewhere", "is not a Rerun gRPC URL"),
])
def test_a_malformed_url_is_input_error(url, message):
    with pytest.raises(InputError, match=message):
        grpc_sink(url)


def test_nothing_listening_is_data_error():
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    with pytest.raises(DataError, match="no Rerun viewer or server is listening at"):
        grpc_sink(url)
    with pytest.raises(DataError, match="no Rerun viewer or server is listening"):
        Recorder(None, model=SCENE, recording_id="x", stream=url)


def test_a_recorder_needs_a_file_or_a_stream():
    with pytest.raises(ParameterError, match="needs a file path, a live stream URL"):
        Recorder(None, model=SCENE, recording_id="x")


@pytest.mark.parametrize("argv", [
    ["--connect", "nonsense"],
    ["--connect", "rerun+http://127.0.0.1:{port}/proxy"],
    ["--live", "--no-record", "--connect", "rerun+http://127.0.0.1:{port}/proxy"],
    ["--no-record", "--out", "x.rrd"],
])
def test_bad_live_options_are_one_line_exit_two_before_the_run(short, tmp_path, argv):
    argv = [a.replace("{port}", str(free_port())) for a in argv]
    out = tmp_path / "never.rrd"
    argv = [a if a != "x.rrd" else str(out) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "run", str(short), *argv], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""  # refused before the run: no metrics table
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin run: error: "), proc.stderr
    assert not out.exists()


def test_spawn_without_a_display_is_one_line(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("display detection is Linux-only")
    with pytest.raises(DataError, match="no display for a Rerun viewer"):
        spawn_viewer(port=free_port())


def test_spawn_reuses_a_viewer_already_listening(server):
    url, _, _ = server
    port = int(url.rsplit(":", 1)[1].split("/")[0])
    assert spawn_viewer(port=port) == url


# ------------------------------------------------------------------ streaming
def test_live_stream_carries_what_the_file_holds(short, tmp_path, server, capsys):
    import json

    url, saved, proc = server
    out = tmp_path / "run.rrd"
    code = main(["run", str(short), "--json", "--connect", url, "--out", str(out)])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["live"] == url and result["recording"] == str(out.resolve())
    stop(proc, saved)
    file_rows, file_static = data(out)
    live_rows, live_static = data(saved)
    assert "/world/auv" in file_rows and "/world/trail" in file_rows and "/world/path" in file_static
    assert live_static == file_static
    assert live_rows == file_rows
    steps = round(result["sim_time_s"] / 0.1) + 1
    assert file_rows["/world/auv"] == steps


def test_live_only_writes_no_file(short, tmp_path, server, capsys, monkeypatch):
    url, saved, proc = server
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(short), "--connect", url, "--no-record"]) == 0
    assert "live stream" in capsys.readouterr().out
    stop(proc, saved)
    rows, _ = data(saved)
    assert rows["/world/auv"] > 100
    assert [p for p in tmp_path.rglob("*.rrd") if p != saved] == []


def test_a_lost_stream_keeps_the_file_whole(tmp_path, server):
    url, _, proc = server
    out = tmp_path / "lost.rrd"
    with Recorder(out, model=SCENE, recording_id="lost", stream=url, flush_every=50) as rec:
        for i in range(100):
            rec.append(i * 0.1, {"eta": np.array([0.1 * i, 0, 2, 0, 0, 0])})
        rec.flush()
        proc.kill()
        proc.wait(timeout=10)
        time.sleep(0.3)
        for i in range(100, 300):
            rec.append(i * 0.1, {"eta": np.array([0.1 * i, 0, 2, 0, 0, 0])})
    assert rec.stream_error is not None  # noted, not raised: the run's result is not lost
    rows, _ = data(out)
    assert rows["/world/auv"] == 300
