"""A rolling restart behind nginx with durable jobs (--data-dir, issue 28).

Three replicas, each with a data directory of its own, behind deploy/nginx as the other
proxy tests run it. One online job per replica, each watched through the proxy by a
client that reconnects as the clients do (on `shutdown` or a cut stream, with
`Last-Event-ID`, backing off while the proxy answers 503 `replica-unavailable` with
Retry-After). Each replica in turn is stopped (SIGTERM, as a rolling update does) and
started again on its port and directory; after each restart every job takes a new load.
No job and no acknowledged load is lost, and each watcher's event ids run on without a
gap or a duplicate through every restart.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import httpx

from test_proxy import (
    BINARY, DEPLOY, GRACE_SECS, LOOPBACK_LISTEN, NGINX, NODES, PATIENCE, PROBLEM,
    assert_problem, free_port, node_of, wait_until,
)

JOB = {"problem": PROBLEM, "online": True}


class DurableReplica:
    def __init__(self, node: str, work: Path) -> None:
        self.node = node
        self.port, self.probe_port = free_port(), free_port()
        self.data = work / f"{node}-data"
        self.work = work
        self.url = f"http://127.0.0.1:{self.port}"
        self.probe = f"http://127.0.0.1:{self.probe_port}"
        self.starts = 0
        self.start()

    def start(self) -> None:
        self.starts += 1
        self.log = open(self.work / f"{self.node}-{self.starts}.log", "wb")
        self.process = subprocess.Popen(
            [BINARY, "serve", "--addr", f"127.0.0.1:{self.port}",
             "--probe-addr", f"127.0.0.1:{self.probe_port}", "--node-id", self.node,
             "--shutdown-grace-secs", str(GRACE_SECS), "--data-dir", str(self.data)],
            stdout=self.log, stderr=subprocess.STDOUT)
        wait_until(lambda: httpx.get(f"{self.probe}/readyz", timeout=1).status_code == 200,
                   f"{self.node} ready")

    def stop(self) -> None:
        self.process.send_signal(signal.SIGTERM)
        assert self.process.wait(GRACE_SECS + PATIENCE) == 0
        self.log.close()


class Watcher:
    """A job's events through the proxy, reconnecting after `shutdown` or a cut stream
    with Last-Event-ID, and backing off on 503 for as long as its Retry-After says."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.ids: list[int] = []
        self.events: list[tuple[str, dict]] = []
        self.reconnects = 0
        self.unavailable = 0
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stopping.is_set():
            headers = {"last-event-id": str(self.ids[-1])} if self.ids else {}
            try:
                with httpx.stream("GET", self.url, headers=headers,
                                  timeout=httpx.Timeout(30, read=60)) as response:
                    if response.status_code == 503:
                        self.unavailable += 1
                        time.sleep(float(response.headers.get("retry-after", "1")) / 4)
                        continue
                    assert response.status_code == 200, response.status_code
                    kind, data, id = "message", [], None
                    for line in response.iter_lines():
                        if line.startswith("event:"):
                            kind = line[6:].strip()
                        elif line.startswith("id:"):
                            id = int(line[3:].strip())
                        elif line.startswith("data:"):
                            data.append(line[5:].strip())
                        elif line == "":
                            if data:
                                if id is not None:
                                    self.ids.append(id)
                                self.events.append((kind, json.loads("\n".join(data))))
                            kind, data, id = "message", [], None
            except httpx.HTTPError:
                pass
            self.reconnects += 1
            time.sleep(0.05)

    def wait_for(self, check, what: str) -> None:
        wait_until(lambda: any(check(kind, data) for kind, data in list(self.events)), what)


def test_a_rolling_restart_loses_no_job_no_load_and_no_event() -> None:
    work = Path(tempfile.mkdtemp(prefix="grasp-force-rolling-"))
    replicas = {node: DurableReplica(node, work) for node in NODES}
    prefix = work / "nginx"
    for sub in ("conf", "logs", "temp"):
        (prefix / sub).mkdir(parents=True)
    shutil.copy(DEPLOY / "nginx.conf", prefix / "conf")
    shutil.copy(DEPLOY / "grasp-force.conf", prefix / "conf")
    proxy_port = free_port()
    listen = (DEPLOY / "grasp-force-listen.conf").read_text()
    (prefix / "conf" / "grasp-force-listen.conf").write_text(
        LOOPBACK_LISTEN.sub(f"listen 127.0.0.1:{proxy_port};", listen))
    fleet = subprocess.run(
        [str(DEPLOY / "fleet-conf.sh"), *(f"{r.node}=127.0.0.1:{r.port}" for r in replicas.values())],
        check=True, capture_output=True, text=True).stdout
    (prefix / "conf" / "fleet.conf").write_text(fleet)
    conf = str(prefix / "conf" / "nginx.conf")
    extra = "daemon off;" + (" user root;" if os.geteuid() == 0 else "")
    nginx = subprocess.Popen([NGINX, "-p", str(prefix), "-c", conf, "-g", extra])
    url = f"http://127.0.0.1:{proxy_port}"
    watchers: list[Watcher] = []
    try:
        wait_until(lambda: httpx.get(f"{url}/readyz", timeout=1).status_code == 200, "nginx")
        client = httpx.Client(base_url=url, timeout=PATIENCE)
        jobs = {}
        for node in NODES:
            created = client.post("/v1/jobs", params={"node": node}, json=JOB)
            assert created.status_code == 201, created.text
            jobs[node] = created.json()["id"]
            assert node_of(jobs[node]) == node
        watchers = [Watcher(f"{url}/v1/jobs/{jobs[node]}/events") for node in NODES]
        for watcher in watchers:
            watcher.wait_for(lambda kind, data: kind == "converged"
                             or (kind == "snapshot" and data["state"] == "converged"),
                             "the first convergence")
        acknowledged = {node: 0 for node in NODES}
        for turn, node in enumerate(NODES):
            replica = replicas[node]
            replica.stop()
            # While it is down its jobs answer 503 with Retry-After: it is restarting.
            down = client.get(f"/v1/jobs/{jobs[node]}")
            assert_problem(down, 503, "replica-unavailable")
            assert down.headers["retry-after"] == "1"
            replica.start()
            for other in NODES:
                load = {"force": [0.0, 0.0, -5.0 - 0.25 * (turn + 1)], "point": [0.5, 0.5, 0.5]}
                put = client.put(f"/v1/jobs/{jobs[other]}/load", json=load)
                assert put.status_code == 200, put.text
                acknowledged[other] = put.json()["load_version"]
            for other, watcher in zip(NODES, watchers):
                version = acknowledged[other]
                watcher.wait_for(lambda kind, data, v=version: kind == "converged"
                                 and data["load_version"] == v,
                                 f"{other}'s convergence under load {version}")
        for node, watcher in zip(NODES, watchers):
            view = client.get(f"/v1/jobs/{jobs[node]}").json()
            assert view["load_version"] == acknowledged[node] == len(NODES), view
            ids = watcher.ids
            assert ids == list(range(ids[0], ids[0] + len(ids))), f"{node}: a gap or a duplicate in {ids}"
            kinds = [kind for kind, _ in watcher.events]
            assert "shutdown" in kinds, f"{node}'s watcher never saw its replica restart"
            assert watcher.reconnects >= 1
        print("rolling restart: " + ", ".join(
            f"{node} {len(w.ids)} events, {w.reconnects} reconnects, {w.unavailable} 503s"
            for node, w in zip(NODES, watchers)))
    finally:
        for watcher in watchers:
            watcher.stopping.set()
        nginx.terminate()
        nginx.wait(10)
        for replica in replicas.values():
            if replica.process.poll() is None:
                replica.process.kill()
            replica.process.wait(10)
        shutil.rmtree(work, ignore_errors=True)
