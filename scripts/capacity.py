"""Capacity figures for the README (scripts/bench-proxy.sh runs it against one replica):
batch candidates per second, and what a job and a watcher hold (the server's RSS delta).

    python3 scripts/capacity.py BASE_URL SERVER_PID CORES
"""

import json
import resource
import socket
import sys
import time
import urllib.error
import urllib.request

BASE, PID, CORES = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
HOST, PORT = BASE.removeprefix("http://").split(":")


def rss() -> int:
    for line in open(f"/proc/{PID}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def post(path: str, body: dict) -> dict:
    request = urllib.request.Request(BASE + path, json.dumps(body).encode(),
                                     {"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=600) as response:
        return json.load(response)


def get(path: str) -> dict:
    with urllib.request.urlopen(BASE + path, timeout=60) as response:
        return json.load(response)


iso = json.load(open("examples/paper-ex1-iso.json"))
g16 = json.load(open("examples/grasp-16.json"))
print("| batch | candidates | seconds (best of 3) | candidates/s | per core |")
print("| --- | ---: | ---: | ---: | ---: |")
for name, problem, count in [("paper-ex1-iso, exact", iso, 10000), ("grasp-16, exact", g16, 1000)]:
    best = float("inf")
    for _ in range(3):
        started = time.monotonic()
        answer = post("/v1/batch", {"candidates": [problem] * count, "solver": {"method": "exact"}})
        best = min(best, time.monotonic() - started)
        assert len(answer["results"]) == count
    print(f"| {name} | {count} | {best:.2f} | {count / best:,.0f} | {count / best / CORES:,.0f} |")

JOBS = 500
before = rss()
def create() -> str:
    while True:  # the queue holds jobs waiting for a worker; beyond it, 503: wait
        try:
            return post("/v1/jobs", {"problem": iso, "online": True})["id"]
        except urllib.error.HTTPError as error:
            if error.code != 503:
                raise
            time.sleep(0.05)


ids = [create() for _ in range(JOBS)]
deadline = time.monotonic() + 120
while time.monotonic() < deadline:
    states = [job["state"] for job in get("/v1/jobs?limit=500")["jobs"]]
    if states.count("converged") >= JOBS:
        break
    time.sleep(0.5)
time.sleep(1)
per_job = (rss() - before) / JOBS
print(f"\n{JOBS} online jobs (paper-ex1-iso, parked): RSS +{(rss() - before) / 2**20:.1f} MiB, "
      f"{per_job / 1024:.0f} KiB per job")

WATCHERS = 1000
soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 8192), hard))
before = rss()
sockets = []
for _ in range(WATCHERS):
    sock = socket.create_connection((HOST, int(PORT)))
    sock.sendall(f"GET /v1/jobs/{ids[0]}/events HTTP/1.1\r\nHost: {HOST}\r\n\r\n".encode())
    sockets.append(sock)
for sock in sockets:
    sock.settimeout(30)
    assert b"200" in sock.recv(65536).split(b"\r\n")[0]
time.sleep(1)
print(f"{WATCHERS} watchers of one job: RSS +{(rss() - before) / 2**20:.1f} MiB, "
      f"{(rss() - before) / WATCHERS / 1024:.1f} KiB per watcher")
for sock in sockets:
    sock.close()
for id in ids:
    urllib.request.urlopen(urllib.request.Request(f"{BASE}/v1/jobs/{id}", method="DELETE"), timeout=30).close()
