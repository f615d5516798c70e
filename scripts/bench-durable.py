#!/usr/bin/env python3
"""Durable jobs (--data-dir) against jobs in memory, side by side in one run
(BENCHMARKS.md, "Durable jobs"): job creation and `PUT .../load` latency (p50, p99),
restart to ready with 256 live jobs, and the bytes stored per job and per load change.

    taskset -c 1 python3 scripts/bench-durable.py [BINARY]   # the server goes on core 0

The server runs pinned to core 0 (taskset) with one worker, this load generator on the
core it is given (core 1 above), one request at a time on a kept-alive connection. Only
the standard library: http.client, sqlite3 (to checkpoint the store before measuring
its size).
"""

from __future__ import annotations

import http.client
import json
import os
import shutil
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BINARY = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target" / "release" / "grasp-force")
PROBLEM = json.loads((ROOT / "examples" / "paper-ex1-iso.json").read_text())
JOB = json.dumps({"problem": PROBLEM, "online": True})
CREATIONS = 400
LOADS = 400
LIVE = 256


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path | None, port: int | None = None) -> None:
        self.port = port or free_port()
        args = ["taskset", "-c", "0", BINARY, "serve", "--addr", f"127.0.0.1:{self.port}",
                "--node-id", "bench", "--workers", "1", "--max-live-jobs", "100000"]
        if data_dir is not None:
            args += ["--data-dir", str(data_dir)]
        self.started = time.monotonic()
        self.process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                        env={**os.environ, "RUST_LOG": "warn"})
        self.ready_after = self.wait_ready()
        self.connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)

    def wait_ready(self) -> float:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=5)
                connection.request("GET", "/readyz")
                if connection.getresponse().status == 200:
                    return time.monotonic() - self.started
            except OSError:
                pass
            time.sleep(0.002)
        raise SystemExit("the server never got ready")

    def call(self, method: str, path: str, body: str | None = None) -> tuple[int, dict, float]:
        headers = {"content-type": "application/json"} if body else {}
        started = time.perf_counter()
        self.connection.request(method, path, body=body, headers=headers)
        response = self.connection.getresponse()
        data = response.read()
        elapsed = time.perf_counter() - started
        return response.status, (json.loads(data) if data else {}), elapsed

    def wait_parked(self, id: str, version: int) -> None:
        while True:
            _, view, _ = self.call("GET", f"/v1/jobs/{id}")
            if view["state"] == "converged" and view["load_version"] == version:
                return
            time.sleep(0.0005)

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(10)


def percentiles(samples: list[float]) -> tuple[float, float]:
    ordered = sorted(samples)
    return statistics.median(ordered) * 1e3, ordered[int(0.99 * (len(ordered) - 1))] * 1e3


def store_bytes(data_dir: Path) -> int:
    # The server is stopped: fold the write-ahead log into the database, then measure.
    database = sqlite3.connect(data_dir / "jobs.sqlite")
    database.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    database.close()
    return sum(path.stat().st_size for path in data_dir.iterdir())


def run(durable: bool, work: Path) -> dict:
    data_dir = work / "data" if durable else None
    server = Server(data_dir)
    created = []
    creation = []
    for _ in range(CREATIONS):
        status, view, elapsed = server.call("POST", "/v1/jobs", JOB)
        assert status == 201, (status, view)
        creation.append(elapsed)
        created.append(view["id"])
    for id in created:
        server.wait_parked(id, 0)
    # Loads on one job, each sent once the job has parked again (an online job's usual
    # life: a new load, a convergence, the next load).
    loaded = created[0]
    put = []
    for version in range(1, LOADS + 1):
        load = json.dumps({"force": [0.0, 0.0, -5.0 - 0.001 * version], "point": [0.5, 0.5, 0.5]})
        status, answer, elapsed = server.call("PUT", f"/v1/jobs/{loaded}/load", load)
        assert status == 200, answer
        put.append(elapsed)
        server.wait_parked(loaded, version)
    result = {"create": percentiles(creation), "put": percentiles(put)}
    server.kill()
    if durable:
        assert data_dir is not None
        total = store_bytes(data_dir)
        # The store with the jobs but without the loads, for the per-load figure.
        loads_only = sqlite3.connect(data_dir / "jobs.sqlite").execute(
            "SELECT sum(length(body) + length(optimum) + 24) FROM loads").fetchone()[0]
        jobs_only = sqlite3.connect(data_dir / "jobs.sqlite").execute(
            "SELECT sum(length(body) + length(limits) + length(id) + 40) FROM jobs").fetchone()[0]
        result["bytes_on_disk"] = total
        result["bytes_per_job"] = jobs_only / CREATIONS
        result["bytes_per_load"] = loads_only / LOADS
        result["disk_per_job"] = total / CREATIONS
        # Restart to ready: 256 live parked jobs, each with one load taken.
        shutil.rmtree(data_dir)
        server = Server(data_dir)
        ids = []
        for _ in range(LIVE):
            status, view, _ = server.call("POST", "/v1/jobs", JOB)
            ids.append(view["id"])
        for id in ids:
            server.wait_parked(id, 0)
            server.call("PUT", f"/v1/jobs/{id}/load",
                        json.dumps({"force": [0.0, 0.0, -5.5], "point": [0.5, 0.5, 0.5]}))
        for id in ids:
            server.wait_parked(id, 1)
        port = server.port
        server.kill()
        restarts = []
        for _ in range(5):
            again = Server(data_dir, port)
            restarts.append(again.ready_after)
            _, view, _ = again.call("GET", f"/v1/jobs/{ids[-1]}")
            assert view["state"] == "converged" and view["load_version"] == 1, view
            again.kill()
        result["restart"] = (statistics.median(restarts) * 1e3, max(restarts) * 1e3)
    return result


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="grasp-bench-durable-"))
    try:
        memory = run(False, work)
        store = run(True, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"{'':32} {'memory':>18} {'--data-dir':>18} {'ratio':>7}")
    for key, name in (("create", "POST /v1/jobs"), ("put", "PUT .../load (parked job)")):
        for index, label in ((0, "p50"), (1, "p99")):
            a, b = memory[key][index], store[key][index]
            print(f"{name + ' ' + label:32} {a:15.3f} ms {b:15.3f} ms {b / a:7.2f}")
    print(f"restart to ready, {LIVE} live jobs: median {store['restart'][0]:.0f} ms, "
          f"worst {store['restart'][1]:.0f} ms (5 restarts)")
    print(f"stored per job (request, limits, id): {store['bytes_per_job']:.0f} B; "
          f"per load change (body, answer): {store['bytes_per_load']:.0f} B; "
          f"on disk after {CREATIONS} jobs and {LOADS} loads: {store['bytes_on_disk'] / 1024:.0f} KiB "
          f"({store['disk_per_job']:.0f} B a job, pages and indexes included)")


if __name__ == "__main__":
    main()
