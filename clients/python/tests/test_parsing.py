"""The client's parsers and error mapping, without a server (httpx.MockTransport)."""

from __future__ import annotations

import json
from typing import Iterable, List

import httpx
import pytest

from grasp_force_client import (
    Client,
    GraspForceError,
    ServerError,
    TransportError,
    Unavailable,
)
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
        stream = gf.watch("abc", every=10, last_event_id="41")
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
