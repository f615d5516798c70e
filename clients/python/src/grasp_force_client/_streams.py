"""Streamed answers: NDJSON batch results and a job's server-sent events.

Both are iterators over an open `httpx.Response`. Leaving one early (`break`, an
exception, `close()`, the end of a `with` block, or dropping the last reference to it)
closes the response, hence the connection: the server stops a batch whose client has
gone, and gives an event stream's place back.
"""

from __future__ import annotations

import json
import logging
import time
from typing import Any, Callable, Dict, Iterator, List, Optional

import httpx

from .errors import GraspForceError, NotFound, TransportError, Unavailable, transport_error
from .types import BatchSummary, Event, Result, Scores


def split_lines(chunks: Iterator[bytes], *, cr: bool) -> Iterator[bytes]:
    """Lines of a byte stream, without their ends.

    Lines end with `\\n`, and when `cr` also with `\\r\\n` or a lone `\\r` (SSE's line
    ends). Only these bytes end a line, never other Unicode line separators, which may
    appear inside JSON strings. A last line without an end is yielded too.
    """
    buffer = b""
    for chunk in chunks:
        if not chunk:
            continue
        buffer += chunk
        start = 0
        while True:
            newline = buffer.find(b"\n", start)
            if cr:
                carriage = buffer.find(b"\r", start, newline if newline >= 0 else len(buffer))
                if carriage >= 0:
                    if carriage + 1 == len(buffer):
                        # A `\r` at the chunk's end: wait, a `\n` may follow.
                        break
                    yield buffer[start:carriage]
                    start = carriage + (2 if buffer[carriage + 1 : carriage + 2] == b"\n" else 1)
                    continue
            if newline < 0:
                break
            yield buffer[start:newline]
            start = newline + 1
        buffer = buffer[start:]
    if cr and buffer.endswith(b"\r"):
        buffer = buffer[:-1]
        yield buffer
        return
    if buffer:
        yield buffer


def parse_sse(lines: Iterator[bytes]) -> Iterator[Event]:
    """Server-sent events (the WHATWG parsing rules) from a stream's lines."""
    name = ""
    data: List[str] = []
    last_id: Optional[str] = None
    for raw in lines:
        line = raw.decode("utf-8", errors="replace")
        if not line:
            if data:
                text = "\n".join(data)
                try:
                    payload: Any = json.loads(text)
                except ValueError:
                    payload = text
                yield Event(event=name or "message", id=last_id, data=payload)
            name = ""
            data = []
            continue
        if line.startswith(":"):
            continue  # a comment: the server's keep-alive
        field, colon, value = line.partition(":")
        if colon and value.startswith(" "):
            value = value[1:]
        if field == "event":
            name = value
        elif field == "data":
            data.append(value)
        elif field == "id":
            if "\0" not in value:
                last_id = value
        # `retry` and unknown fields are ignored.


def _chunks(response: httpx.Response, what: str) -> Iterator[bytes]:
    try:
        for chunk in response.iter_bytes():
            yield chunk
    except httpx.TransportError as exc:
        raise transport_error(exc, f"{what} was cut") from exc
    except httpx.StreamError as exc:
        raise transport_error(exc, f"{what} could not be read") from exc


class _Stream:
    """An open streamed response, closed at its end, on error, or when left.

    The reading generator holds the response and the stream's state, never the stream
    itself: dropping the last reference to a stream (a `for` loop left by `break`)
    frees it at once, and that closes the response.
    """

    _iter: Iterator[Any]

    def __init__(self, response: Optional[httpx.Response]) -> None:
        self._response = response

    def close(self) -> None:
        """Closes the response (and its connection, when not read to its end)."""
        response, self._response = self._response, None
        if response is not None:
            response.close()
        reader = getattr(self, "_iter", None)
        if reader is not None and hasattr(reader, "close"):
            reader.close()

    @property
    def closed(self) -> bool:
        return self._response is None or self._response.is_closed

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown, a dead connection: nothing to do
            pass


class _ScoreState:
    def __init__(self) -> None:
        self.results: Dict[int, Result] = {}
        self.closing: Optional[Dict[str, Any]] = None
        self.ranking: Optional[List[int]] = None
        self.summary: Optional[BatchSummary] = None
        self.elapsed_ms: Optional[float] = None


def _read_results(response: httpx.Response, state: _ScoreState) -> Iterator[Result]:
    what = "the batch's result stream"
    try:
        for line in split_lines(_chunks(response, what), cr=False):
            if not line.strip():
                continue
            try:
                item = json.loads(line)
            except ValueError as exc:
                raise TransportError(
                    f"{what} sent a line that is not JSON: {line[:200]!r}", title="bad stream"
                ) from exc
            if isinstance(item, dict) and "index" in item:
                result = Result.from_json(item)
                state.results[result.index] = result
                yield result
            elif isinstance(item, dict) and "ranking" in item:
                state.closing = item
                state.ranking = [int(i) for i in item["ranking"]]
                state.summary = BatchSummary.from_json(item.get("summary") or {})
                elapsed = item.get("elapsed_ms")
                state.elapsed_ms = float(elapsed) if isinstance(elapsed, (int, float)) else None
                return
            else:
                raise TransportError(
                    f"{what} sent an unexpected line: {line[:200]!r}", title="bad stream"
                )
        raise TransportError(
            f"{what} ended after {len(state.results)} results, before its closing line",
            title="stream cut",
        )
    finally:
        response.close()


class ScoreStream(_Stream):
    """The results of `Client.score`, as the server finishes them (in any order).

    Iterate it for `Result`s; the iteration ends after the server's closing line, which
    sets `ranking` (the indices of the candidates that hold the load, best first),
    `summary` and `elapsed_ms` (all `None` until then). `collect()` reads the rest and
    gives every result in input order with the ranking. Leaving it early (`break`,
    `close()`, the end of a `with` block) closes the response, which stops the batch on
    the server.
    """

    def __init__(self, response: httpx.Response) -> None:
        super().__init__(response)
        self._state = _ScoreState()
        self._iter = _read_results(response, self._state)

    def __enter__(self) -> "ScoreStream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> "ScoreStream":
        return self

    def __next__(self) -> Result:
        result: Result = next(self._iter)
        return result

    @property
    def ranking(self) -> Optional[List[int]]:
        return self._state.ranking

    @property
    def summary(self) -> Optional[BatchSummary]:
        return self._state.summary

    @property
    def elapsed_ms(self) -> Optional[float]:
        return self._state.elapsed_ms

    @property
    def closing(self) -> Optional[Dict[str, Any]]:
        """The closing line as the server sent it."""
        return self._state.closing

    @property
    def received(self) -> int:
        """Results received so far."""
        return len(self._state.results)

    def collect(self) -> Scores:
        """Reads the rest of the stream: every result in input order, and the ranking."""
        for _ in self:
            pass
        state = self._state
        assert state.closing is not None and state.ranking is not None
        assert state.summary is not None
        count = state.summary.candidates
        missing = [index for index in range(count) if index not in state.results]
        if missing:
            raise GraspForceError(
                f"the batch's stream closed without results for candidates {missing[:10]}",
                title="incomplete batch",
            )
        return Scores(
            results=[state.results[index] for index in range(count)],
            ranking=list(state.ranking),
            summary=state.summary,
            elapsed_ms=state.elapsed_ms or 0.0,
            raw=dict(state.closing),
        )


class _EventState:
    def __init__(self) -> None:
        self.last_event_id: Optional[str] = None
        self.ended_by: Optional[Event] = None


def _read_events(response: httpx.Response, state: _EventState) -> Iterator[Event]:
    try:
        for event in parse_sse(split_lines(_chunks(response, "the job's event stream"), cr=True)):
            if event.id is not None:
                state.last_event_id = event.id
            if event.event in ("done", "shutdown"):
                state.ended_by = event
                yield event
                return
            yield event
        raise TransportError(
            "the job's event stream ended before `done` or `shutdown`", title="stream cut"
        )
    finally:
        response.close()


#: Where a watch that reconnects says so (and `on_reconnect`, when given).
LOG = logging.getLogger("grasp_force_client")

#: Waits between reconnections: doubling from a quarter second to 8 s, 30 tries (about
#: three minutes): a replica's restart takes seconds.
BACKOFF_FIRST = 0.25
BACKOFF_MAX = 8.0
BACKOFF_TRIES = 30


def _reconnecting(
    first: Optional[httpx.Response],
    reopen: Callable[[Optional[str]], Optional[httpx.Response]],
    state: _EventState,
    on_reconnect: Optional[Callable[[str], None]],
    sleep: Callable[[float], None],
) -> Iterator[Event]:
    """The events of `first`, and after a cut (a `shutdown` with `resumes`: a server with
    --data-dir restarting; or a connection lost) those of `reopen(last_event_id)`, backing
    off while the server or its proxy answers 503 or cannot be reached. A `shutdown` that
    says `resumes: false` (a server without --data-dir: the job ends with it) ends the
    stream as before."""
    response = first
    while True:
        if response is None:
            return
        reason = None
        try:
            for event in _read_events(response, state):
                if event.event == "shutdown" and isinstance(event.data, dict) \
                        and event.data.get("resumes"):
                    # A durable job's server restarting: it comes back with the job.
                    reason = str(event.data.get("detail", "the server is restarting"))
                    break
                yield event
            else:
                return
        except TransportError as exc:
            reason = str(exc)
        state.ended_by = None
        tries = 0
        while True:
            wait = min(BACKOFF_FIRST * 2 ** min(tries, 5), BACKOFF_MAX)
            tries += 1
            message = f"{reason}; reconnecting in {wait:.2f} s"
            if state.last_event_id is not None:
                message += f", to resume after event {state.last_event_id}"
            LOG.warning(message)
            if on_reconnect is not None:
                on_reconnect(message)
            sleep(wait)
            try:
                response = reopen(state.last_event_id)
                break
            except NotFound:
                # Back without the job: it restarted without its jobs.
                raise
            except Unavailable as exc:
                reason = str(exc)
                if exc.retry_after:
                    sleep(max(0.0, exc.retry_after - wait))
            except TransportError as exc:
                reason = str(exc)
            if tries >= BACKOFF_TRIES:
                raise TransportError(
                    f"{reason}; gave up after {BACKOFF_TRIES} reconnections", title="stream cut"
                )
        resumed = f"reconnected, resuming after event {state.last_event_id}"
        LOG.warning(resumed)
        if on_reconnect is not None:
            on_reconnect(resumed)


class EventStream(_Stream):
    """A job's events (`Client.watch`), ending after `done` or `shutdown`.

    `last_event_id` is the id of the last event read: `Client.watch(job,
    last_event_id=...)` resumes after it while the server still holds the events. A
    stream the server cut before `done` or `shutdown` raises `TransportError`. Leaving
    it early closes the response, giving the stream's place on the server back.

    Opened with `reopen` (`Client.watch(..., reconnect=True)`, the default), a stream cut
    before the job ended (a server with --data-dir restarting says so with a `shutdown`
    whose `resumes` is true; a lost connection; 503 from the proxy meanwhile) is opened again with
    `Last-Event-ID`, backing off, the events going on without a gap or a duplicate; each
    reconnection is logged (logger `grasp_force_client`) and told to `on_reconnect`.
    """

    def __init__(
        self,
        response: Optional[httpx.Response],
        reopen: Optional[Callable[[Optional[str]], Optional[httpx.Response]]] = None,
        on_reconnect: Optional[Callable[[str], None]] = None,
        sleep: Optional[Callable[[float], None]] = None,
    ) -> None:
        super().__init__(response)
        self._state = _EventState()
        if reopen is not None:
            # The clock is looked up at each wait (a test replaces `time.sleep`).
            pause = sleep or (lambda seconds: time.sleep(seconds))
            self._iter = _reconnecting(response, reopen, self._state, on_reconnect, pause)
        else:
            self._iter = (
                _read_events(response, self._state) if response is not None else iter(())
            )

    def __enter__(self) -> "EventStream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> "EventStream":
        return self

    def __next__(self) -> Event:
        event: Event = next(self._iter)
        return event

    @property
    def last_event_id(self) -> Optional[str]:
        return self._state.last_event_id

    @property
    def ended_by(self) -> Optional[Event]:
        """The event that ended the stream (`done` or `shutdown`), once read."""
        return self._state.ended_by
