"""The synchronous client of the grasp-force HTTP service."""

from __future__ import annotations

from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    Iterator,
    List,
    Mapping,
    Optional,
    Sequence,
    Union,
)
from urllib.parse import quote

import httpx

from ._json import plain
from ._streams import EventStream, ScoreStream
from .errors import error_from_response, transport_error
from .types import (
    BatchSummary,
    Example,
    Job,
    JobHistory,
    JobSummary,
    LoadAccepted,
    ProblemLike,
    Result,
    Scores,
    Solution,
    Vector3,
)

__all__ = ["Client", "DEFAULT_URL"]

DEFAULT_URL = "http://127.0.0.1:8080"
NDJSON = "application/x-ndjson"

JobRef = Union[str, Job, JobSummary]
TimeoutLike = Union[float, httpx.Timeout, None]


def _job_id(job: JobRef) -> str:
    ident = job if isinstance(job, str) else job.id
    if not ident:
        raise ValueError("a job id must not be empty")
    return quote(ident, safe="")


def _solver_block(
    solver: Optional[Mapping[str, Any]], fields: Mapping[str, Any]
) -> Optional[Dict[str, Any]]:
    """`solver` and keyword fields merged; fields set to `None` are left out."""
    block: Dict[str, Any] = {}
    if solver:
        block.update(solver)
    block.update(fields)
    block = {key: value for key, value in block.items() if value is not None}
    return block or None


class Client:
    """A client of one grasp-force server.

    ```python
    with Client("http://127.0.0.1:8080", token=None) as gf:
        solution = gf.solve(problem)
    ```

    `token` is sent as `Authorization: Bearer` (a server started with `--token` refuses
    requests without it: `Unauthorized`). `timeout` (seconds, or an `httpx.Timeout`)
    bounds connecting and each read; for `watch` it must exceed the server's
    `--keep-alive-secs` (15 by default), and for `score_all` the whole batch's time.
    Every error answer raises `GraspForceError` (a subclass by status); a failed
    connection or a timeout raises `TransportError`, one of them.

    A client holds a connection pool: use it as a context manager, or `close()` it.
    It is not meant to be shared between threads while a stream of it is being read
    elsewhere (httpx's own rules apply).
    """

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        token: Optional[str] = None,
        timeout: TimeoutLike = 60.0,
        *,
        headers: Optional[Mapping[str, str]] = None,
        transport: Optional[httpx.BaseTransport] = None,
    ) -> None:
        all_headers = {"accept": "application/json", "user-agent": "grasp-force-client/0.1"}
        all_headers.update(headers or {})
        if token is not None:
            all_headers["authorization"] = f"Bearer {token}"
        self.base_url = base_url.rstrip("/")
        self._http = httpx.Client(
            base_url=self.base_url,
            headers=all_headers,
            timeout=timeout if isinstance(timeout, httpx.Timeout) else httpx.Timeout(timeout),
            transport=transport,
            follow_redirects=False,
        )

    def __repr__(self) -> str:
        return f"Client({self.base_url!r})"

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Closes the connection pool (streams still open are closed with it)."""
        self._http.close()

    # The plumbing: every call goes through these two.

    def _request(
        self,
        method: str,
        path: str,
        *,
        json: Any = None,
        params: Optional[Mapping[str, Any]] = None,
        timeout: TimeoutLike = None,
    ) -> httpx.Response:
        extra: Dict[str, Any] = {}
        if timeout is not None:
            extra["timeout"] = timeout
        try:
            response = self._http.request(
                method, path, json=plain(json), params=params, **extra
            )
        except httpx.TransportError as exc:
            raise transport_error(exc, f"{method} {path} got no answer") from exc
        if response.status_code >= 400:
            raise error_from_response(response)
        return response

    def _stream(
        self,
        method: str,
        path: str,
        *,
        json: Any = None,
        params: Optional[Mapping[str, Any]] = None,
        headers: Optional[Mapping[str, str]] = None,
    ) -> httpx.Response:
        """An open response (the caller closes it), or the error its status says."""
        request = self._http.build_request(
            method, path, json=plain(json), params=params, headers=headers
        )
        try:
            response = self._http.send(request, stream=True)
        except httpx.TransportError as exc:
            raise transport_error(exc, f"{method} {path} got no answer") from exc
        if response.status_code >= 400:
            try:
                response.read()
            except httpx.HTTPError as exc:
                response.close()
                raise transport_error(exc, f"{method} {path}: the error answer was cut") from exc
            response.close()
            raise error_from_response(response)
        return response

    # Solving.

    def solve(
        self, problem: ProblemLike, solver: Optional[Mapping[str, Any]] = None, **fields: Any
    ) -> Solution:
        """`POST /v1/solve`: one problem's Solution.

        Solver settings come as keywords (`method="ep", encoding="dual", seed=1`) or as a
        `solver` mapping; a keyword set to `None` is left out. Vectors and matrices may
        be numpy arrays or any other sequences (sent as JSON lists).
        """
        body: Dict[str, Any] = {"problem": problem}
        block = _solver_block(solver, fields)
        if block is not None:
            body["solver"] = block
        solution: Solution = self._request("POST", "/v1/solve", json=body).json()
        return solution

    @staticmethod
    def _batch_body(
        candidates: Iterable[ProblemLike],
        solver: Optional[Mapping[str, Any]],
        rank_by: Optional[str],
        forces: bool,
        measures: Optional[Sequence[str]],
        loads: Optional[Sequence[Mapping[str, Any]]],
        extra: Mapping[str, Any],
    ) -> Dict[str, Any]:
        body: Dict[str, Any] = {"candidates": list(candidates)}
        if solver:
            body["solver"] = dict(solver)
        if rank_by is not None:
            body["rank_by"] = rank_by
        if forces:
            body["forces"] = True
        if measures is not None:
            body["measures"] = list(measures)
        if loads is not None:
            body["loads"] = list(loads)
        body.update(extra)
        return body

    def score(
        self,
        candidates: Iterable[ProblemLike],
        *,
        solver: Optional[Mapping[str, Any]] = None,
        rank_by: Optional[str] = None,
        forces: bool = False,
        measures: Optional[Sequence[str]] = None,
        loads: Optional[Sequence[Mapping[str, Any]]] = None,
        **extra: Any,
    ) -> ScoreStream:
        """`POST /v1/batch`, streamed: each candidate's `Result` as the server finishes it.

        ```python
        with gf.score(candidates) as results:
            for result in results:        # in the order they finish; result.index
                ...
            print(results.ranking)        # set once the stream has ended
        ```

        A bad envelope (`rank_by`, `solver`, too many candidates) raises here; a bad
        candidate comes back as a result whose `error` names its field
        (`candidates[3].contacts[1].normal`). `rank_by`, `measures`, `loads` and any other
        keyword are sent as given, for the server to judge. Leaving the iteration early
        closes the response, and the server stops the batch.
        """
        body = self._batch_body(candidates, solver, rank_by, forces, measures, loads, extra)
        response = self._stream("POST", "/v1/batch", json=body, headers={"accept": NDJSON})
        return ScoreStream(response)

    def score_all(
        self,
        candidates: Iterable[ProblemLike],
        *,
        solver: Optional[Mapping[str, Any]] = None,
        rank_by: Optional[str] = None,
        forces: bool = False,
        measures: Optional[Sequence[str]] = None,
        loads: Optional[Sequence[Mapping[str, Any]]] = None,
        timeout: TimeoutLike = None,
        **extra: Any,
    ) -> Scores:
        """`POST /v1/batch` as one JSON answer: every result in input order, the ranking.

        The server answers once the whole batch is solved: `timeout` (default the
        client's) must cover it.
        """
        body = self._batch_body(candidates, solver, rank_by, forces, measures, loads, extra)
        data = self._request("POST", "/v1/batch", json=body, timeout=timeout).json()
        return Scores(
            results=[Result.from_json(item) for item in data["results"]],
            ranking=[int(index) for index in data["ranking"]],
            summary=BatchSummary.from_json(data["summary"]),
            elapsed_ms=float(data.get("elapsed_ms", 0.0)),
            raw=data,
        )

    # Jobs.

    def create_job(
        self,
        problem: ProblemLike,
        online: bool = False,
        solver: Optional[Mapping[str, Any]] = None,
        **fields: Any,
    ) -> Job:
        """`POST /v1/jobs`: starts an EP job (`online=True` keeps it for new loads)."""
        body: Dict[str, Any] = {"problem": problem, "online": bool(online)}
        block = _solver_block(solver, fields)
        if block is not None:
            body["solver"] = block
        return Job.from_json(self._request("POST", "/v1/jobs", json=body).json())

    def job(self, job: JobRef) -> Job:
        """`GET /v1/jobs/{id}`."""
        return Job.from_json(self._request("GET", f"/v1/jobs/{_job_id(job)}").json())

    def jobs(
        self,
        state: Union[str, Sequence[str], None] = None,
        *,
        page_size: Optional[int] = None,
    ) -> Iterator[JobSummary]:
        """`GET /v1/jobs`: every job the server knows, newest first, page after page.

        `state` filters (`"running"`, or several: `["running", "converged"]`);
        `page_size` is the server's `limit` (default 50, at most 500).
        """
        params: Dict[str, Any] = {}
        if state is not None:
            params["state"] = state if isinstance(state, str) else ",".join(state)
        if page_size is not None:
            params["limit"] = page_size
        page = self._request("GET", "/v1/jobs", params=params).json()
        while True:
            for item in page.get("jobs", []):
                yield JobSummary.from_json(item)
            following = (page.get("links") or {}).get("next")
            if not following:
                return
            # The link is the next page's URL path with its query, filters included.
            page = self._request("GET", following).json()

    def set_load(
        self,
        job: JobRef,
        force: Vector3,
        torque: Optional[Vector3] = None,
        point: Optional[Vector3] = None,
    ) -> LoadAccepted:
        """`PUT /v1/jobs/{id}/load`: a new load; answers its version and exact optimum."""
        body: Dict[str, Any] = {"force": force}
        if torque is not None:
            body["torque"] = torque
        if point is not None:
            body["point"] = point
        response = self._request("PUT", f"/v1/jobs/{_job_id(job)}/load", json=body)
        return LoadAccepted.from_json(response.json())

    def cancel(self, job: JobRef) -> Job:
        """`DELETE /v1/jobs/{id}`: the job's state after the cancel (`cancelled`, or
        `cancelling` while its solver stops)."""
        return Job.from_json(self._request("DELETE", f"/v1/jobs/{_job_id(job)}").json())

    def history(self, job: JobRef) -> JobHistory:
        """`GET /v1/jobs/{id}/history`: per load version, the convergence curve."""
        response = self._request("GET", f"/v1/jobs/{_job_id(job)}/history")
        history: JobHistory = response.json()
        return history

    def watch(
        self,
        job: JobRef,
        every: Optional[int] = None,
        *,
        last_event_id: Optional[str] = None,
        reconnect: bool = True,
        on_reconnect: Optional[Callable[[str], None]] = None,
    ) -> EventStream:
        """`GET /v1/jobs/{id}/events`: the job's events, ending after `done` or `shutdown`.

        First a `snapshot` (the job and its history), then `progress` (every `every`-th
        generation, when given), `load`, `converged` (an online job then parks: the
        stream stays open until its next load), `lagged`, and `done`. With
        `last_event_id` the server resumes after that event while it holds it; after a
        finished job's `done` the stream is empty.

        With `reconnect` (the default), a stream cut before the job ended is opened
        again by itself with `Last-Event-ID`, backing off (a server with `--data-dir`
        restarting, a rolling update behind the proxy, which answers 503
        `replica-unavailable` meanwhile); each reconnection is logged (logger
        `grasp_force_client`, WARNING) and passed to `on_reconnect` as a sentence. A server
        back without the job raises `NotFound`.
        """
        params: Dict[str, Any] = {}
        if every is not None:
            params["every"] = every
        path = f"/v1/jobs/{_job_id(job)}/events"

        def open_stream(after: Optional[str]) -> Optional[httpx.Response]:
            headers = {"accept": "text/event-stream", "cache-control": "no-cache"}
            if after is not None:
                headers["last-event-id"] = str(after)
            response = self._stream("GET", path, params=params, headers=headers)
            if response.status_code == 204:
                response.close()
                return None
            return response

        response = open_stream(last_event_id)
        if not reconnect:
            return EventStream(response)
        return EventStream(response, reopen=open_stream, on_reconnect=on_reconnect)

    # The rest.

    def examples(self) -> List[Example]:
        """`GET /v1/examples`: the example problems shipped with the server."""
        data = self._request("GET", "/v1/examples").json()
        return [Example.from_json(item) for item in data.get("examples", [])]

    def metrics(self) -> str:
        """`GET /metrics`: the Prometheus text."""
        return self._request("GET", "/metrics").text

    def ready(self) -> bool:
        """`GET /readyz`: whether the server takes work (False while draining)."""
        try:
            response = self._http.get("/readyz")
        except httpx.TransportError as exc:
            raise transport_error(exc, "GET /readyz got no answer") from exc
        return response.status_code == 200
