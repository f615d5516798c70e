"""The client's parsers and error mapping, without a server (httpx.MockTransport)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Dict, Iterable, List, Tuple

import httpx
import numpy as np
import pytest

from grasp_force_client import (
    Client,
    GraspForceError,
    ReplicaUnavailable,
    ServerError,
    TransportError,
    Unavailable,
)
from grasp_force_client import _streams
from grasp_force_client._streams import parse_sse, split_lines


def lines(chunks: Iterable[bytes], cr: bool) -> List[bytes]:
    return list(split_lines(iter(chunks), cr=cr))


def test_split_lines_on_every_line_end_across_chunks() -> None:
    assert lines([b"a\nb", b"c\r", b"\nd\re", b"\r", b"\r\n", b"f"], cr=True) == [
        b"a", b"bc", b"d", b"e", b"", b"f"
    ]
    assert lines([b"x\r"], cr=True) == [b"x"]
    assert lines([b"x\r\ny\n"], cr=True) == [b"x", b"y"]
    # NDJSON: only `\n` ends a line.
    assert lines([b'{"a":"b\rc"}\n{"d"', b":1}\n"], cr=False) == [b'{"a":"b\rc"}', b'{"d":1}']


def test_a_unicode_line_separator_inside_json_does_not_split_it() -> None:
    text = '{"detail":"one\u2028two\u0085three"}'.encode()
    assert lines([text + b"\n"], cr=True) == [text]
    assert lines([text + b"\n"], cr=False) == [text]


def test_parse_sse_follows_the_event_stream_rules() -> None:
    stream = (
        b": keep-alive\n\n"
        b"id: 7\nevent: progress\ndata: {\"generation\": 3,\n"
        b"data: \"load_version\": 0}\n\n"
        b"event: lagged\ndata:{\"skipped\": 2}\n\n"
        b"id\nevent: odd\ndata: not json\n\n"
        b"data: no name\nretry: 100\n\n"
        b"event: empty\n\n"
        b"id: 9\nevent: done\ndata: {}\n"
    )
    chunks = [stream[i : i + 5] for i in range(0, len(stream), 5)]
    events = list(parse_sse(split_lines(iter(chunks), cr=True)))
    assert [(e.event, e.id) for e in events] == [
        ("progress", "7"),
        ("lagged", "7"),  # the last event id carries on
        ("odd", ""),
        ("message", ""),
    ]
    assert events[0].data == {"generation": 3, "load_version": 0}
    assert events[0].load_version == 0 and events[0].generation == 3
    assert events[1].data == {"skipped": 2}
    assert events[2].data == "not json"
    # The last event has no blank line after it: an unfinished event is not dispatched.


def mock(handler) -> Client:
    return Client("http://grasp-force.test", transport=httpx.MockTransport(handler))


def test_a_cut_result_stream_raises() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        assert request.headers["accept"] == "application/x-ndjson"
        body = json.loads(request.content)
        assert body["measures"] == ["force_closure", "load_margin"]
        assert body["loads"] == [{"force": [0, 0, -1]}]
        assert body["rank_by"] == "load_margin" and body["forces"] is True
        assert body["future"] == 1
        line = {"index": 0, "status": "optimal", "norm": 1.0, "normal_norm": 1.0,
                "feasible": True, "residuals": {}, "measures": {"force_closure": True}}
        return httpx.Response(200, content=json.dumps(line).encode() + b"\n",
                              headers={"content-type": "application/x-ndjson"})

    with mock(handler) as gf:
        stream = gf.score([{}], measures=["force_closure", "load_margin"],
                          loads=[{"force": [0, 0, -1]}], rank_by="load_margin", forces=True,
                          future=1)
        first = next(stream)
        assert first.measures == {"force_closure": True}
        with pytest.raises(TransportError) as caught:
            next(stream)
        assert "before its closing line" in caught.value.detail
        assert stream.closed


def test_a_cut_event_stream_raises() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        assert request.headers["last-event-id"] == "41"
        assert request.url.params["every"] == "10"
        return httpx.Response(200, content=b"id: 42\nevent: progress\ndata: {}\n\n",
                              headers={"content-type": "text/event-stream"})

    with mock(handler) as gf:
        stream = gf.watch("abc", every=10, last_event_id="41", reconnect=False)
        assert next(stream).id == "42"
        with pytest.raises(TransportError):
            next(stream)
        assert stream.last_event_id == "42"


def test_error_answers_carry_the_problem_fields() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        if request.url.path == "/v1/solve":
            return httpx.Response(
                503,
                json={"type": "urn:grasp-force:problem:overloaded", "title": "Overloaded",
                      "status": 503, "detail": "every worker is busy"},
                headers={"retry-after": "2", "content-type": "application/problem+json"},
            )
        return httpx.Response(502, text="<html>bad gateway</html>")

    with mock(handler) as gf:
        with pytest.raises(Unavailable) as caught:
            gf.solve({})
        assert caught.value.retry_after == 2.0
        assert caught.value.slug == "overloaded"
        assert caught.value.detail == "every worker is busy"
        assert str(caught.value) == "503 overloaded: every worker is busy"
        with pytest.raises(ServerError) as other:
            gf.score([{}])
        assert other.value.status == 502 and other.value.type is None
        assert "bad gateway" in other.value.detail
        assert isinstance(other.value, GraspForceError)


def test_the_token_is_sent_and_never_shown() -> None:
    seen = {}

    def handler(request: httpx.Request) -> httpx.Response:
        seen["authorization"] = request.headers.get("authorization")
        return httpx.Response(200, json={"examples": []})

    gf = Client("http://grasp-force.test/", token="s3cret", transport=httpx.MockTransport(handler))
    assert gf.examples() == []
    assert seen["authorization"] == "Bearer s3cret"
    assert "s3cret" not in repr(gf)
    gf.close()


# The proxy's own answers, as deploy/nginx/grasp-force.conf writes them (read from it, so
# that the client and the proxy cannot drift apart).
NGINX_CONF = Path(__file__).resolve().parents[3] / "deploy" / "nginx" / "grasp-force.conf"


def proxy_answer(location: str) -> Tuple[int, Dict[str, object], Dict[str, str]]:
    """The status, problem body and headers the proxy's named location answers with."""
    text = NGINX_CONF.read_text()
    block = re.search(r"location " + re.escape(location) + r" \{(.*?)\n    \}", text, re.S)
    assert block, location
    returned = re.search(r"return (\d{3}) '(.*)';", block.group(1))
    assert returned, block.group(1)
    body = returned.group(2).replace("\\'", "'").replace("$grasp_node", "grasp-force-1")
    headers = {"content-type": "application/problem+json"}
    for name, value in re.findall(r"add_header (\S+) (\S+) always;", block.group(1)):
        headers[name.lower()] = value
    return int(returned.group(1)), json.loads(body), headers


def test_the_proxys_replica_unavailable_is_a_typed_error_with_its_retry_after() -> None:
    answers = {
        "/v1/jobs/grasp-force-1.0123456789abcdef": proxy_answer("@job_replica_unavailable"),
        "/v1/solve": proxy_answer("@unavailable"),
        "/v1/jobs": proxy_answer("@unavailable"),
    }

    def handler(request: httpx.Request) -> httpx.Response:
        status, body, headers = answers[request.url.path]
        return httpx.Response(status, json=body, headers=headers)

    with mock(handler) as gf:
        # A job whose replica does not answer: 503 with Retry-After, since the replica
        # may be restarting with its jobs (--data-dir); not lost.
        with pytest.raises(ReplicaUnavailable) as away:
            gf.job("grasp-force-1.0123456789abcdef")
        assert away.value.status == 503 and not away.value.job_lost
        assert away.value.slug == "replica-unavailable"
        assert "grasp-force-1" in away.value.detail
        assert away.value.retry_after == 1.0
        # No replica takes the work: 503 with the proxy's Retry-After (1 s), caught as
        # any 503 is (`Unavailable`), and as a server error.
        for call in (lambda: gf.solve({}), lambda: list(gf.jobs())):
            with pytest.raises(ReplicaUnavailable) as busy:
                call()
            assert busy.value.status == 503 and not busy.value.job_lost
            assert busy.value.retry_after == 1.0
            assert isinstance(busy.value, Unavailable) and isinstance(busy.value, ServerError)


def test_a_replicas_own_503_stays_a_plain_unavailable() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        return httpx.Response(
            503,
            json={"type": "urn:grasp-force:problem:shutting-down", "title": "Shutting down",
                  "status": 503, "detail": "the server is shutting down"},
            headers={"retry-after": "5"},
        )

    with mock(handler) as gf:
        with pytest.raises(Unavailable) as caught:
            gf.solve({})
        assert not isinstance(caught.value, ReplicaUnavailable)
        assert caught.value.retry_after == 5.0


def test_vectors_go_out_as_json_lists_from_any_sequence_or_numpy_array() -> None:
    seen: List[Dict[str, object]] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(json.loads(request.content))
        if request.url.path.endswith("/load"):
            return httpx.Response(200, json={"load_version": 1, "optimum": {}, "links": {}})
        return httpx.Response(200, json={"status": "optimal"})

    problem = {
        "contacts": [
            {"position": np.array([0.0, 0.75, 0.75]), "normal": (1, 0, 0),
             "friction": np.float64(0.6)},
            {"position": range(3), "normal": (x for x in [0.0, 1.0, 0.0]),
             "friction": np.array([0.6, 0.5]),
             "joints": {"jacobian": np.eye(3)[:, :2], "torque_min": np.full(2, -10.0),
                        "torque_max": [np.int64(10), np.float32(10.0)]}},
        ],
        "load": {"force": np.array([0.0, 0.0, -5.0]), "point": np.zeros(3)},
    }
    with mock(handler) as gf:
        gf.solve(problem, method="exact", seed=np.int64(3))
        gf.set_load("a.0123456789abcdef", np.array([0.0, 2.0, -12.0]), torque=(0, 0, 0))
    sent = seen[0]["problem"]
    assert sent == {
        "contacts": [
            {"position": [0.0, 0.75, 0.75], "normal": [1, 0, 0], "friction": 0.6},
            {"position": [0, 1, 2], "normal": [0.0, 1.0, 0.0], "friction": [0.6, 0.5],
             "joints": {"jacobian": [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]],
                        "torque_min": [-10.0, -10.0], "torque_max": [10, 10.0]}},
        ],
        "load": {"force": [0.0, 0.0, -5.0], "point": [0.0, 0.0, 0.0]},
    }
    assert seen[0]["solver"] == {"method": "exact", "seed": 3}
    assert seen[1] == {"force": [0.0, 2.0, -12.0], "torque": [0, 0, 0]}


def test_a_watch_reconnects_after_a_cut_with_the_last_id_and_backs_off_on_503(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        calls.append(request.headers.get("last-event-id", ""))
        if len(calls) == 1:
            # Cut after event 42, by a restart that says the job goes on.
            return httpx.Response(
                200, headers={"content-type": "text/event-stream"},
                content=b"id: 42\nevent: progress\ndata: {}\n\n"
                        b"event: shutdown\ndata: {\"detail\": \"restarting\", \"resumes\": true}\n\n")
        if len(calls) == 2:
            return httpx.Response(
                503, headers={"retry-after": "1", "content-type": "application/problem+json"},
                json={"type": "urn:grasp-force:problem:replica-unavailable", "title": "t",
                      "status": 503, "detail": "replica restarting"})
        return httpx.Response(200, headers={"content-type": "text/event-stream"},
                              content=b"id: 43\nevent: done\ndata: {\"state\": \"done\"}\n\n")

    told: list[str] = []
    slept: list[float] = []
    monkeypatch.setattr(_streams.time, "sleep", slept.append)  # a clock that does not wait
    with mock(handler) as gf:
        stream = gf.watch("abc", on_reconnect=told.append)
        events = [(event.event, event.id) for event in stream]
    assert events == [("progress", "42"), ("done", "43")]
    assert calls == ["", "42", "42"], "each reconnection resumes after event 42"
    assert sum(slept) >= 1.0, "the proxy's Retry-After is waited"
    assert any("reconnecting in" in line for line in told) and told[-1].startswith("reconnected")
