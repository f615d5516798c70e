"""`Client.watch` through a restart of a server with --data-dir (issue 28): the stream
is cut by the restart (a `shutdown` without an id), the watch waits and reconnects by
itself with Last-Event-ID, says so (to `on_reconnect` and the `grasp_force_client`
logger), and the job's events go on with the next id, without a gap or a duplicate.
"""

from __future__ import annotations

import json
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import httpx

from conftest import binary
from grasp_force_client import Client
from support import REPO, free_port

PROBLEM = json.loads((REPO / "examples" / "paper-ex1-iso.json").read_text())


def serve(port: int, data: Path) -> "subprocess.Popen[bytes]":
    process = subprocess.Popen(
        [str(binary()), "serve", "--addr", f"127.0.0.1:{port}", "--node-id", "durable",
         "--data-dir", str(data)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return process
        except httpx.HTTPError:
            pass
        time.sleep(0.01)
    process.kill()
    raise AssertionError("the server never got ready")


def test_watch_reconnects_through_a_restart_and_says_so() -> None:
    port = free_port()
    data = Path(tempfile.mkdtemp(prefix="grasp-force-durable-"))
    server = serve(port, data)
    try:
        client = Client(f"http://127.0.0.1:{port}", timeout=60.0)
        job = client.create_job(PROBLEM, online=True)
        told: list[str] = []
        events: list[tuple[str, object]] = []
        stream = client.watch(job, on_reconnect=told.append)

        def read() -> None:
            for event in stream:
                events.append((event.event, event.id))
                if event.event == "converged" and event.data["load_version"] == 1:
                    return

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        deadline = time.monotonic() + 60
        while not any(kind == "snapshot" for kind, _ in events):
            assert time.monotonic() < deadline, events
            time.sleep(0.01)
        while client.job(job).state != "converged":
            assert time.monotonic() < deadline
            time.sleep(0.01)
        server.send_signal(signal.SIGTERM)
        assert server.wait(60) == 0
        while not told:
            assert time.monotonic() < deadline, "never told of the cut"
            time.sleep(0.01)
        server = serve(port, data)
        client.set_load(job, [0.0, 0.0, -5.5], point=[0.5, 0.5, 0.5])
        reader.join(60)
        assert not reader.is_alive(), events
        assert any("reconnecting in" in line for line in told), told
        assert any(line.startswith("reconnected") for line in told), told
        ids = [int(id) for _, id in events if id is not None]
        assert ids == list(range(ids[0], ids[0] + len(ids))), f"a gap or a duplicate: {ids}"
        assert "shutdown" not in [kind for kind, _ in events]
    finally:
        server.kill()
        server.wait(10)
