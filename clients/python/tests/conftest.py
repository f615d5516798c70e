"""Live servers for the tests: the release binary, started once per session.

`GRASP_FORCE_BIN` names the binary (default `target/release/grasp-force` of the
repository this package lives in). Two servers run on free loopback ports: an open one,
and one started with a token (given by the environment, never on the command line).
"""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional

import httpx
import pytest

from grasp_force_client import Client

sys.path.insert(0, str(Path(__file__).resolve().parent))

from support import free_port  # noqa: E402

REPO = Path(__file__).resolve().parents[3]


@dataclass
class Server:
    url: str
    token: Optional[str]
    process: "subprocess.Popen[bytes]"
    log: Path

    def client(self, **kwargs: object) -> Client:
        kwargs.setdefault("token", self.token)
        kwargs.setdefault("timeout", 120.0)
        return Client(self.url, **kwargs)  # type: ignore[arg-type]

    def metric(self, name: str) -> float:
        """One unlabelled series of `/metrics`."""
        headers = {"authorization": f"Bearer {self.token}"} if self.token else {}
        text = httpx.get(f"{self.url}/metrics", headers=headers, timeout=30).text
        for line in text.splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[0] == name:
                return float(parts[1])
        raise AssertionError(f"{name} is not in /metrics")


def binary() -> Path:
    path = Path(os.environ.get("GRASP_FORCE_BIN") or REPO / "target" / "release" / "grasp-force")
    path = path.resolve()  # a relative GRASP_FORCE_BIN is relative to the working directory
    if not os.access(path, os.X_OK):
        pytest.exit(f"no grasp-force binary at {path}: build it, or set GRASP_FORCE_BIN", 2)
    return path


def start(token: Optional[str], extra_args: tuple = ()) -> Server:
    """Starts a server on a free port and waits until it is ready (a few tries, since
    another process may take the port between the probe and the bind)."""
    last_log = ""
    for _ in range(5):
        port = free_port()
        env = dict(os.environ)
        env.setdefault("RUST_LOG", "warn")
        env.pop("GRASP_FORCE_TOKEN", None)
        if token is not None:
            env["GRASP_FORCE_TOKEN"] = token
        log = Path(tempfile.mkstemp(prefix=f"grasp-force-{port}-", suffix=".log")[1])
        with open(log, "wb") as out:
            process = subprocess.Popen(
                [str(binary()), "serve", "--addr", f"127.0.0.1:{port}", *extra_args],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and process.poll() is None:
            try:
                if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                    return Server(url=url, token=token, process=process, log=log)
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        process.kill()
        process.wait()
        last_log = log.read_text(errors="replace")
    raise RuntimeError(f"the server did not start; its log:\n{last_log}")


def stop(server: Server) -> None:
    server.process.terminate()
    try:
        server.process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        server.process.kill()
        server.process.wait()
    text = server.log.read_text(errors="replace").strip()
    if text:
        print(f"\nserver log {server.url}:\n{text}")
    server.log.unlink()


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    started = start(None)
    yield started
    stop(started)


@pytest.fixture(scope="session")
def token_server() -> Iterator[Server]:
    started = start(secrets.token_urlsafe(18))
    yield started
    stop(started)


@pytest.fixture()
def gf(server: Server) -> Iterator[Client]:
    with server.client() as client:
        yield client
