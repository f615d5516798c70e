"""Three grasp-force replicas behind nginx (deploy/nginx), on loopback ports.

Run by scripts/proxy.sh, which installs nginx and this test's venv: GRASP_FORCE_BIN is
the release binary, NGINX_BIN the nginx binary (not NGINX: that name means something to
nginx). The tests share one fleet and run in order: the last three take the replicas
away (SIGKILL of one, SIGTERM of another, then SIGKILL of the last).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy" / "nginx"
BINARY = os.environ.get("GRASP_FORCE_BIN", str(ROOT / "target" / "release" / "grasp-force"))
NGINX = os.environ.get("NGINX_BIN", shutil.which("nginx") or "/usr/sbin/nginx")
NODES = ["grasp-force-0", "grasp-force-1", "grasp-force-2"]
# Far more than the long batch's few seconds of work, so that a loaded machine still
# finishes it within the drain; the drain itself ends when its work does, not at the
# grace.
GRACE_SECS = 30
# How long a wait for something that must happen may last: generous, since a wait ends
# as soon as it happens, and only a defect makes it last.
PATIENCE = 120.0
# Candidates of the batch in flight when a replica drains.
LONG_BATCH = 4000
ID = re.compile(r"^([a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?)\.[0-9a-f]{16}$")
PROBLEM = json.loads((ROOT / "examples" / "paper-ex1-iso.json").read_text())
SOLVE = {"problem": PROBLEM, "solver": {"method": "exact"}}
JOB = {"problem": PROBLEM, "online": True}
# The one listen directive of deploy/nginx/grasp-force-listen.conf: loopback, port 8080.
LOOPBACK_LISTEN = re.compile(r"^listen 127\.0\.0\.1:8080;$", re.M)


_GIVEN: set[int] = set()


def free_port() -> int:
    """A loopback port the kernel finds free, never one this run gave already (the
    kernel may hand a released port out again: two replicas must not get the same)."""
    while True:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        if port not in _GIVEN:
            _GIVEN.add(port)
            return port


def wait_until(check, what: str, limit: float = PATIENCE) -> None:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            if check():
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


class Replica:
    def __init__(self, node: str, work: Path) -> None:
        self.node = node
        self.port, self.probe_port = free_port(), free_port()
        self.log = open(work / f"{node}.log", "wb")
        self.process = subprocess.Popen(
            [
                BINARY, "serve",
                "--addr", f"127.0.0.1:{self.port}",
                "--probe-addr", f"127.0.0.1:{self.probe_port}",
                "--node-id", node,
                "--shutdown-grace-secs", str(GRACE_SECS),
            ],
            stdout=self.log, stderr=subprocess.STDOUT,
        )
        self.url = f"http://127.0.0.1:{self.port}"
        self.probe = f"http://127.0.0.1:{self.probe_port}"

    def requests(self, route: str, method: str, status: int) -> float:
        """This replica's count of requests on `route`, from its own /metrics."""
        text = httpx.get(f"{self.url}/metrics", timeout=5).text
        series = f'grasp_force_http_requests_total{{route="{route}",method="{method}",status="{status}"}}'
        for line in text.splitlines():
            if line.startswith(series + " "):
                return float(line.split()[-1])
        return 0.0


class Fleet:
    def __init__(self) -> None:
        self.work = Path(tempfile.mkdtemp(prefix="grasp-force-proxy-"))
        self.replicas = {node: Replica(node, self.work) for node in NODES}
        for replica in self.replicas.values():
            wait_until(lambda r=replica: httpx.get(f"{r.url}/readyz", timeout=1).status_code == 200,
                       f"{replica.node} ready")
        self.proxy_port = free_port()
        self.nginx = self.start_nginx()
        self.url = f"http://127.0.0.1:{self.proxy_port}"
        wait_until(lambda: httpx.get(f"{self.url}/readyz", timeout=1).status_code == 200, "nginx")

    def start_nginx(self) -> subprocess.Popen:
        """nginx from deploy/nginx as it is, but for its port and the fleet's addresses."""
        prefix = self.work / "nginx"
        for sub in ("conf", "logs", "temp"):
            (prefix / sub).mkdir(parents=True)
        shutil.copy(DEPLOY / "nginx.conf", prefix / "conf")
        shutil.copy(DEPLOY / "grasp-force.conf", prefix / "conf")
        # The shipped listen address with the test's port: the same host, loopback.
        listen = (DEPLOY / "grasp-force-listen.conf").read_text()
        assert LOOPBACK_LISTEN.search(listen), listen
        (prefix / "conf" / "grasp-force-listen.conf").write_text(
            LOOPBACK_LISTEN.sub(f"listen 127.0.0.1:{self.proxy_port};", listen))
        fleet = subprocess.run(
            [str(DEPLOY / "fleet-conf.sh"),
             *(f"{r.node}=127.0.0.1:{r.port}" for r in self.replicas.values())],
            check=True, capture_output=True, text=True).stdout
        (prefix / "conf" / "fleet.conf").write_text(fleet)
        conf = str(prefix / "conf" / "nginx.conf")
        extra = "daemon off;" + (" user root;" if os.geteuid() == 0 else "")
        subprocess.run([NGINX, "-t", "-q", "-p", str(prefix), "-c", conf, "-g", extra], check=True)
        return subprocess.Popen([NGINX, "-p", str(prefix), "-c", conf, "-g", extra])

    def stop(self) -> None:
        self.nginx.terminate()
        self.nginx.wait(10)
        for replica in self.replicas.values():
            if replica.process.poll() is None:
                replica.process.kill()
            replica.process.wait(10)
            replica.log.close()
        if os.environ.get("KEEP_PROXY_LOGS"):
            print(f"logs in {self.work}")
        else:
            shutil.rmtree(self.work, ignore_errors=True)


@pytest.fixture(scope="module")
def fleet() -> Iterator[Fleet]:
    fleet = Fleet()
    try:
        yield fleet
    finally:
        fleet.stop()


@pytest.fixture(scope="module")
def client(fleet: Fleet) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=fleet.url, timeout=PATIENCE) as client:
        yield client


def node_of(job_id: str) -> str:
    match = ID.match(job_id)
    assert match, f"{job_id!r} is not {{node}}.{{16 hex}}"
    return match.group(1)


def assert_problem(response: httpx.Response, status: int, kind: str) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json", response.headers
    body = response.json()
    assert body["type"] == f"urn:grasp-force:problem:{kind}", body
    assert body["status"] == status
    assert body["title"] and body["detail"]
    return body


class Events:
    """An SSE stream read on a thread of its own: events as they come, until it ends."""

    def __init__(self, url: str) -> None:
        self.events: list[tuple[str, dict]] = []
        self.ended = threading.Event()
        self.opened = threading.Event()
        self.status: int | None = None
        self.thread = threading.Thread(target=self.read, args=(url,), daemon=True)
        self.thread.start()
        assert self.opened.wait(10), "the stream never opened"

    def read(self, url: str) -> None:
        try:
            with httpx.stream("GET", url, timeout=httpx.Timeout(30, read=60)) as response:
                self.status = response.status_code
                self.content_type = response.headers.get("content-type", "")
                self.opened.set()
                kind, data = "message", []
                for line in response.iter_lines():
                    if line.startswith("event:"):
                        kind = line[6:].strip()
                    elif line.startswith("data:"):
                        data.append(line[5:].strip())
                    elif line == "":
                        if data:
                            self.events.append((kind, json.loads("\n".join(data))))
                        kind, data = "message", []
        except httpx.HTTPError as error:
            self.error = error
        finally:
            self.opened.set()
            self.ended.set()

    def kinds(self) -> list[str]:
        return [kind for kind, _ in self.events]

    def wait_for(self, check, what: str, limit: float = PATIENCE) -> None:
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            if any(check(kind, data) for kind, data in list(self.events)):
                return
            if self.ended.is_set():
                break
            time.sleep(0.02)
        raise AssertionError(f"no {what} in {self.kinds()[-10:]}")


class Load:
    """Solves (and optionally job creations) through the proxy from threads, recording
    every answer, until stopped."""

    def __init__(self, url: str, threads: int = 3, jobs: bool = False) -> None:
        self.url, self.jobs = url, jobs
        self.results: list[tuple[float, str, int, str]] = []
        self.stopping = threading.Event()
        self.threads = [threading.Thread(target=self.run, daemon=True) for _ in range(threads)]
        for thread in self.threads:
            thread.start()

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=PATIENCE) as client:
            turn = 0
            while not self.stopping.is_set():
                turn += 1
                job = self.jobs and turn % 4 == 0
                # Each answer is recorded with the time its request was sent.
                sent = time.monotonic()
                try:
                    response = client.post("/v1/jobs" if job else "/v1/solve", json=JOB if job else SOLVE)
                    node = node_of(response.json()["id"]) if job and response.status_code == 201 else ""
                    self.results.append((sent, "job" if job else "solve", response.status_code, node))
                    if job and response.status_code == 201:
                        client.delete(f"/v1/jobs/{response.json()['id']}")
                except httpx.HTTPError as error:
                    self.results.append((sent, "job" if job else "solve", 0, repr(error)))

    def stop(self) -> list[tuple[float, str, int, str]]:
        self.stopping.set()
        for thread in self.threads:
            thread.join(30)
        return self.results


def test_solves_and_batches_spread_over_every_replica(fleet: Fleet, client: httpx.Client) -> None:
    replicas = fleet.replicas.values()
    solves_before = {r.node: r.requests("/v1/solve", "POST", 200) for r in replicas}
    batches_before = {r.node: r.requests("/v1/batch", "POST", 200) for r in replicas}
    results: list[int] = []

    def solve(count: int) -> None:
        with httpx.Client(base_url=fleet.url, timeout=PATIENCE) as own:
            results.extend(own.post("/v1/solve", json=SOLVE).status_code for _ in range(count))

    threads = [threading.Thread(target=solve, args=(40,)) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert results == [200] * 160
    batch = {"candidates": [PROBLEM] * 20, "solver": {"method": "exact"}}
    for _ in range(6):
        response = client.post("/v1/batch", json=batch)
        assert response.status_code == 200, response.text
        assert len(response.json()["results"]) == 20
    solves = {r.node: r.requests("/v1/solve", "POST", 200) - solves_before[r.node] for r in replicas}
    batches = {r.node: r.requests("/v1/batch", "POST", 200) - batches_before[r.node] for r in replicas}
    print(f"solves per replica: {solves}; batches per replica: {batches}")
    assert sum(solves.values()) == 160
    assert all(count > 0 for count in solves.values()), solves
    assert sum(batches.values()) == 6
    assert all(count > 0 for count in batches.values()), batches


def test_a_job_streams_takes_a_load_and_is_cancelled_through_the_proxy(
    fleet: Fleet, client: httpx.Client
) -> None:
    created = client.post("/v1/jobs", json=JOB)
    assert created.status_code == 201, created.text
    job = created.json()
    node = node_of(job["id"])
    assert node in fleet.replicas
    assert created.headers["location"] == f"/v1/jobs/{job['id']}" == job["links"]["self"]
    # The replica the id names is the one that holds it.
    assert httpx.get(f"{fleet.replicas[node].url}/v1/jobs/{job['id']}").status_code == 200
    for other in set(fleet.replicas) - {node}:
        assert httpx.get(f"{fleet.replicas[other].url}/v1/jobs/{job['id']}").status_code == 404
    events = Events(f"{fleet.url}/v1/jobs/{job['id']}/events")
    assert events.status == 200 and events.content_type.startswith("text/event-stream")
    events.wait_for(lambda kind, _: kind == "snapshot", "snapshot")
    for _ in range(3):  # requests on the job all reach its replica
        assert client.get(f"/v1/jobs/{job['id']}").json()["id"] == job["id"]
    load = client.put(f"/v1/jobs/{job['id']}/load", json={"force": [0.0, 2.0, -12.0]})
    assert load.status_code == 200, load.text
    assert load.json()["load_version"] == 1
    # The stream tells the new load, then the EP's run under it (converged, as the job
    # is online: it parks until the next load).
    events.wait_for(lambda kind, data: kind == "load" and data["load_version"] == 1, "the load")
    events.wait_for(lambda kind, data: kind == "converged" and data["load_version"] == 1,
                    "convergence under the new load")
    cancelled = client.delete(f"/v1/jobs/{job['id']}")
    assert cancelled.status_code == 202, cancelled.text
    assert cancelled.json()["state"] in ("cancelled", "cancelling")
    assert events.ended.wait(PATIENCE), "the stream did not end after the cancel"
    assert events.kinds()[-1] == "done" and events.events[-1][1]["state"] == "cancelled"
    history = client.get(f"/v1/jobs/{job['id']}/history")
    assert history.status_code == 200 and history.json()["id"] == job["id"]
    # A list is per replica; its links keep naming the replica.
    listed = client.get("/v1/jobs", params={"node": node, "limit": 1})
    assert listed.status_code == 200
    assert listed.json()["jobs"][0]["id"] == job["id"]
    assert listed.json()["links"]["next"] is None or f"node={node}" in listed.json()["links"]["next"]
    # The proxy's own answers are problem details, never HTML.
    assert_problem(client.get("/v1/jobs/nowhere.0123456789abcdef"), 404, "job-not-found")
    assert_problem(client.get("/v1/jobs/not-an-id/events"), 404, "job-not-found")
    assert_problem(client.get("/v1/jobs", params={"node": "nowhere"}), 404, "job-not-found")
    assert_problem(client.get("/metrics"), 404, "not-found")
    assert_problem(client.post("/v1/solve", content=b"x" * (3 << 20),
                               headers={"content-type": "application/json"}), 413, "payload-too-large")


def test_the_loopback_setup_listens_on_127_0_0_1_only(fleet: Fleet) -> None:
    # The shipped file has exactly one listen directive, and it is the loopback one.
    listens = [line for line in (DEPLOY / "grasp-force-listen.conf").read_text().splitlines()
               if line.strip().startswith("listen")]
    assert listens == ["listen 127.0.0.1:8080;"], listens
    assert not re.search(r"^\s*listen\b", (DEPLOY / "grasp-force.conf").read_text(), re.M)
    # Bound to 127.0.0.1, not to every interface: another loopback address of this host
    # (Linux routes all of 127/8 to lo) is refused, which `listen 8080;` would accept.
    assert httpx.get(f"{fleet.url}/healthz", timeout=5).status_code == 200
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"http://127.0.0.2:{fleet.proxy_port}/healthz", timeout=5)


def test_a_replica_killed_mid_run_loses_its_jobs_only(fleet: Fleet, client: httpx.Client) -> None:
    victim, *others = fleet.replicas.values()
    jobs = {}
    for replica in fleet.replicas.values():
        response = client.post("/v1/jobs", params={"node": replica.node}, json=JOB)
        assert response.status_code == 201, response.text
        assert node_of(response.json()["id"]) == replica.node
        jobs[replica.node] = response.json()["id"]
    streams = {node: Events(f"{fleet.url}/v1/jobs/{id}/events") for node, id in jobs.items()}
    for stream in streams.values():
        stream.wait_for(lambda kind, _: kind == "snapshot", "snapshot")
    load = Load(fleet.url)
    # Counts, not durations: some solves answered before the kill, and 50 sent after it
    # past the upstream's fail_timeout (2 s), when nginx tries the dead replica again.
    wait_until(lambda: len(load.results) >= 10, "solves before the kill")
    killed_at = time.monotonic()
    victim.process.send_signal(signal.SIGKILL)
    victim.process.wait(5)
    time.sleep(3.0)  # at least this long: past the fail_timeout
    retried_at = time.monotonic()
    wait_until(lambda: sum(r[0] >= retried_at for r in load.results) >= 50, "solves after the kill")
    results = load.stop()
    before = [r for r in results if r[0] < killed_at]
    after = [r for r in results if r[0] >= killed_at]
    failed = [r for r in results if r[2] != 200]
    print(f"solves: {len(before)} before the kill, {len(after)} after, {len(failed)} failed")
    assert before and len(after) > 50
    assert not failed, failed[:5]
    # The dead replica's job: problem details from the proxy, whatever the request.
    dead = jobs[victim.node]
    assert streams[victim.node].ended.wait(PATIENCE), "the dead replica's stream stays open"
    for response in (
        client.get(f"/v1/jobs/{dead}"),
        client.get(f"/v1/jobs/{dead}/events"),
        client.get(f"/v1/jobs/{dead}/history"),
        client.put(f"/v1/jobs/{dead}/load", json={"force": [0.0, 0.0, -6.0]}),
        client.delete(f"/v1/jobs/{dead}"),
    ):
        # 503 with Retry-After: the proxy cannot tell a dead replica from a restarting
        # one (with --data-dir, its jobs come back with it).
        body = assert_problem(response, 503, "replica-unavailable")
        assert response.headers["retry-after"] == "1"
        assert victim.node in body["detail"]
    # Its list (`?node=` names the replica): 503 with Retry-After, as stateless work no
    # replica takes; the replica may come back under its name (a StatefulSet pod does),
    # with none of its old jobs.
    listed = client.get("/v1/jobs", params={"node": victim.node})
    assert_problem(listed, 503, "replica-unavailable")
    assert listed.headers["retry-after"] == "1"
    # A node no replica of the fleet is named: 404, as for its jobs.
    assert_problem(client.get("/v1/jobs", params={"node": "grasp-force-9"}), 404, "job-not-found")
    # The other replicas' jobs lost nothing: their streams went on through the kill and
    # they still take loads.
    for replica in others:
        id = jobs[replica.node]
        stream = streams[replica.node]
        assert not stream.ended.is_set(), f"{replica.node}'s stream ended: {stream.kinds()[-3:]}"
        seen = len(stream.events)
        put = client.put(f"/v1/jobs/{id}/load", json={"force": [0.0, 1.0, -8.0]})
        assert put.status_code == 200, put.text
        stream.wait_for(lambda kind, data: kind == "converged" and data["load_version"] == 1,
                        f"{replica.node}'s convergence under its new load")
        assert len(stream.events) > seen
        assert client.get(f"/v1/jobs/{id}").json()["state"] in ("running", "converged")
        assert client.delete(f"/v1/jobs/{id}").status_code == 202
        assert stream.ended.wait(PATIENCE) and stream.kinds()[-1] == "done"
    # Resubmitted, the dead replica's job starts elsewhere.
    again = client.post("/v1/jobs", json=JOB)
    assert again.status_code == 201
    assert node_of(again.json()["id"]) != victim.node
    client.delete(f"/v1/jobs/{again.json()['id']}")


def test_sigterm_drains_a_replica_while_new_work_moves_away(fleet: Fleet, client: httpx.Client) -> None:
    alive = [r for r in fleet.replicas.values() if r.process.poll() is None]
    assert len(alive) == 2
    draining, other = alive
    job = client.post("/v1/jobs", params={"node": draining.node}, json=JOB)
    assert job.status_code == 201, job.text
    stream = Events(f"{fleet.url}/v1/jobs/{job.json()['id']}/events")
    stream.wait_for(lambda kind, _: kind == "snapshot", "snapshot")
    load = Load(fleet.url, jobs=True)
    # A long batch a client sent to the replica itself (one to a few seconds of work: a
    # plain exact solve of this grasp now takes some 35 us, so each candidate also asks
    # for two measures, about 0.55 ms a candidate on one core): in flight when the drain
    # starts, it keeps the replica draining, and is answered.
    grasp16 = json.loads((ROOT / "examples" / "grasp-16.json").read_text())
    long_batch: list[httpx.Response] = []
    sender = threading.Thread(target=lambda: long_batch.append(httpx.post(
        f"{draining.url}/v1/batch",
        json={"candidates": [grasp16] * LONG_BATCH, "solver": {"method": "exact"},
              "measures": ["force_closure", "load_margin"]},
        timeout=PATIENCE)), daemon=True)
    wait_until(lambda: len(load.results) >= 10, "the load under way")
    sender.start()
    wait_until(lambda: float(next(
        line.split()[-1] for line in httpx.get(f"{draining.url}/metrics").text.splitlines()
        if line.startswith("grasp_force_batch_candidates_in_flight"))) > 0, "the long batch in flight")
    draining.process.send_signal(signal.SIGTERM)
    # Its probe says 503 while it drains; from then on it takes no new work (the same
    # flag refuses both), whenever the signal reached it.
    wait_until(lambda: httpx.get(f"{draining.probe}/readyz", timeout=1).status_code == 503,
               "readyz 503 on the draining replica")
    draining_at = time.monotonic()
    assert stream.ended.wait(PATIENCE), "the draining replica's stream stays open"
    last, data = stream.events[-1]
    # Its job is cancelled (the stream ends with `done`, cancelled); a stream whose job
    # has not stopped by half the grace ends with `shutdown`.
    assert last == "shutdown" or (last == "done" and data["state"] == "cancelled"), stream.kinds()[-3:]
    sender.join(GRACE_SECS + PATIENCE)
    assert long_batch and long_batch[0].status_code == 200, long_batch
    assert len(long_batch[0].json()["results"]) == LONG_BATCH
    assert draining.process.wait(GRACE_SECS + PATIENCE) == 0
    # Jobs created after the drain began, to see where they went.
    wait_until(lambda: sum(r[1] == "job" and r[0] > draining_at for r in load.results) >= 2,
               "jobs created during the drain")
    results = load.stop()
    failed = [r for r in results if r[2] not in (200, 201)]
    jobs_after = [r for r in results if r[1] == "job" and r[0] > draining_at]
    print(f"during the drain: {len(results)} requests ({sum(r[1] == 'job' for r in results)} new jobs), "
          f"{len(failed)} failed; the stream ended with {last}")
    assert not failed, failed[:5]
    assert jobs_after and all(r[3] == other.node for r in jobs_after), jobs_after[:5]
    batch = client.post("/v1/batch", json={"candidates": [PROBLEM] * 5, "solver": {"method": "exact"}})
    assert batch.status_code == 200
    # The drained replica's job is gone with it.
    assert_problem(client.get(f"/v1/jobs/{job.json()['id']}"), 503, "replica-unavailable")


def test_with_no_replica_left_the_proxy_answers_problem_details(fleet: Fleet, client: httpx.Client) -> None:
    for replica in fleet.replicas.values():
        if replica.process.poll() is None:
            replica.process.send_signal(signal.SIGKILL)
            replica.process.wait(5)
    response = client.post("/v1/solve", json=SOLVE)
    assert_problem(response, 503, "replica-unavailable")
    assert response.headers["retry-after"] == "1"
    assert_problem(client.get("/v1/examples"), 503, "replica-unavailable")
