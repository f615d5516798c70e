"""Errors: one exception class, `GraspForceError`, carrying the server's problem details.

Every error answer of grasp-force is `application/problem+json` (RFC 9457): `type`
(`urn:grasp-force:problem:<slug>`), `title`, `status`, `detail`, and for validation errors
`field`, the JSON path of the offending field. The exception carries them as attributes,
with `retry_after` (seconds, from the `Retry-After` header of a 503) when given.

Subclasses let a caller catch one kind: `ClientError` (4xx) with `Unauthorized` (401),
`NotFound` (404), `Conflict` (409) and `InvalidRequest` (400, 413, 415, 422);
`ServerError` (5xx) with `Unavailable` (503: overloaded, too many streams, shutting
down) and its subclass `ReplicaUnavailable` (the proxy of deploy/nginx: a replica that
does not answer, 503 with Retry-After for a job's replica restarting or gone, 502 from
older proxies, 504); `TransportError` when no answer came (connection
refused, a timeout, a stream cut before its end), `status` then being `None`.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Type

import httpx

PROBLEM_PREFIX = "urn:grasp-force:problem:"
#: The proxy's problem type for a replica that does not answer (deploy/nginx).
REPLICA_UNAVAILABLE = PROBLEM_PREFIX + "replica-unavailable"


class GraspForceError(Exception):
    """An error answer of the server, or no answer at all (`TransportError`)."""

    def __init__(
        self,
        detail: str,
        *,
        type: Optional[str] = None,
        title: Optional[str] = None,
        status: Optional[int] = None,
        field: Optional[str] = None,
        retry_after: Optional[float] = None,
        problem: Optional[Mapping[str, Any]] = None,
    ) -> None:
        super().__init__(detail)
        self.type = type
        self.title = title
        self.status = status
        self.detail = detail
        self.field = field
        self.retry_after = retry_after
        #: The problem+json body as the server sent it (empty when there was none).
        self.problem: Dict[str, Any] = dict(problem or {})

    @property
    def slug(self) -> Optional[str]:
        """The problem type's last part (`invalid-request`, `overloaded`, ...)."""
        if self.type and self.type.startswith(PROBLEM_PREFIX):
            return self.type[len(PROBLEM_PREFIX) :]
        return None

    def __str__(self) -> str:
        head = f"{self.status} " if self.status is not None else ""
        kind = f"{self.slug}: " if self.slug else (f"{self.title}: " if self.title else "")
        return f"{head}{kind}{self.detail}"

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(status={self.status!r}, type={self.type!r}, "
            f"field={self.field!r}, detail={self.detail!r})"
        )


class ClientError(GraspForceError):
    """A 4xx answer: the request was refused."""


class InvalidRequest(ClientError):
    """400, 413, 415 or 422: the body or query is not a valid request (`field` names it)."""


class Unauthorized(ClientError):
    """401: the server has a token and the request did not present it."""


class NotFound(ClientError):
    """404: no such job (or route)."""


class Conflict(ClientError):
    """409: the job has finished."""


class ServerError(GraspForceError):
    """A 5xx answer."""


class Unavailable(ServerError):
    """503: the server is full (`overloaded`, `too-many-streams`) or shutting down.

    `retry_after` says when to try again, when the server said.
    """


class ReplicaUnavailable(Unavailable):
    """The proxy in front of several replicas (deploy/nginx) found none to answer: its
    `replica-unavailable` problem.

    - 503: the replica a job id names does not answer: it is restarting, draining, or
      gone (the proxy cannot tell). A replica with `--data-dir` has its jobs again once
      it is back, so retry after `retry_after` (1 s from the shipped proxy); `watch`
      does by itself. A replica back without the job answers 404 (`NotFound`).
      Also: no replica could take stateless work (a solve, a batch, a new job), or the
      replica a list names (`GET /v1/jobs?node=`) does not answer.
    - 502: what proxies before issue 28 answered for a job whose replica did not
      answer (`job_lost`).
    - 504: a replica did not answer in time.
    """

    @property
    def job_lost(self) -> bool:
        """Whether an older proxy said the job is gone with its replica (502). The
        shipped proxy answers 503 instead: the replica may be restarting with the job."""
        return self.status == 502


class TransportError(GraspForceError):
    """No (complete) answer: the connection failed, timed out, or a stream was cut."""


_BY_STATUS: Dict[int, Type[GraspForceError]] = {
    400: InvalidRequest,
    401: Unauthorized,
    404: NotFound,
    409: Conflict,
    413: InvalidRequest,
    415: InvalidRequest,
    422: InvalidRequest,
    503: Unavailable,
}


def _retry_after(value: Optional[str]) -> Optional[float]:
    if value is None:
        return None
    try:
        seconds = float(value.strip())
    except ValueError:
        # An HTTP date: grasp-force sends seconds; leave anything else to the caller.
        return None
    return seconds if seconds >= 0 else None


def error_from_response(response: httpx.Response) -> GraspForceError:
    """The exception for an error answer whose body has been read."""
    status = response.status_code
    cls = _BY_STATUS.get(status) or (ServerError if status >= 500 else ClientError)
    problem: Dict[str, Any] = {}
    try:
        body = response.json()
        if isinstance(body, dict):
            problem = body
    except ValueError:
        pass
    if problem.get("type") == REPLICA_UNAVAILABLE and status >= 500:
        cls = ReplicaUnavailable
    detail = problem.get("detail")
    if not isinstance(detail, str):
        text = response.text.strip()
        detail = text[:500] if text else f"HTTP {status} {response.reason_phrase}".strip()
    field, kind, title = problem.get("field"), problem.get("type"), problem.get("title")
    return cls(
        detail,
        type=kind if isinstance(kind, str) else None,
        title=title if isinstance(title, str) else response.reason_phrase or None,
        status=status,
        field=field if isinstance(field, str) else None,
        retry_after=_retry_after(response.headers.get("retry-after")),
        problem=problem,
    )


def transport_error(exc: BaseException, what: str) -> TransportError:
    """Wraps an httpx transport failure (`raise transport_error(e, ...) from e`)."""
    return TransportError(f"{what}: {type(exc).__name__}: {exc}", title="transport error")
