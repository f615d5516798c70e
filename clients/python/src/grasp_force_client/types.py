"""The service's JSON, typed.

Inputs (`Problem`, `Contact`, `Load`, the solver block) and the Solution are `TypedDict`s:
plain dicts, exactly as the server reads and writes them (README.md of the repository:
"Problem JSON", "Solution JSON"). What the client builds from answers (a batch result,
a job, an event) are dataclasses whose `raw` field keeps the whole JSON object, so a
field the server adds later is never lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Protocol, Sequence, TypedDict, Union


class SupportsToList(Protocol):
    """An array that converts itself to lists (a numpy array, without importing numpy)."""

    def tolist(self) -> Any: ...


#: A 3-vector: a list, a tuple, a numpy array, any sequence of numbers.
Vector3 = Union[Sequence[float], SupportsToList]
#: A matrix (a Jacobian's rows): nested sequences or a 2-d numpy array.
Matrix = Union[Sequence[Sequence[float]], SupportsToList]

#: What the client accepts where the API takes a problem: a `Problem` or any mapping
#: holding one (the server validates it and names the offending field).
ProblemLike = Mapping[str, Any]


class Load(TypedDict, total=False):
    force: Vector3
    torque: Optional[Vector3]
    point: Optional[Vector3]


class Joints(TypedDict):
    jacobian: Matrix
    torque_min: Union[Sequence[float], SupportsToList]
    torque_max: Union[Sequence[float], SupportsToList]


class Contact(TypedDict, total=False):
    position: Vector3
    normal: Vector3
    tangent: Optional[Vector3]
    #: mu, or [mu_1, mu_2]; the number 0 is a frictionless contact.
    friction: Union[float, Sequence[float], SupportsToList]
    #: gamma >= 0, a length: above 0 a soft finger, which also applies a torsion tau_n
    #: about its normal, sqrt((r_t1/mu_1)^2 + (r_t2/mu_2)^2 + (tau_n/gamma)^2) <= r_n.
    torsional_friction: Optional[float]
    #: r_n <= max_normal_force (> 0); absent: unbounded.
    max_normal_force: Optional[float]
    joints: Optional[Joints]


class Problem(TypedDict):
    contacts: List[Contact]
    load: Load


class Residuals(TypedDict):
    equilibrium: float
    friction: float
    torque: float


class _ContactForceRequired(TypedDict):
    normal_force: float
    tangential: List[float]
    force: List[float]


class ContactForce(_ContactForceRequired, total=False):
    #: A soft finger's torsion tau_n about its normal (force times length); absent for
    #: a point or frictionless contact.
    torsion: float


class Optimum(TypedDict):
    of: str
    norm: float
    lower_bound: float
    gap: float


class LimitApplied(TypedDict):
    field: str
    requested: int
    applied: int


class Solution(TypedDict, total=False):
    status: str
    method: str
    objective: str
    encoding: str
    contacts: List[ContactForce]
    norm: float
    normal_norm: float
    residuals: Residuals
    feasible: bool
    iterations: int
    #: Exact answers: the stage of the solve that answered ("newton", "warm_newton",
    #: "prepared_grasp", "interior_point", "standard_tolerances", "refined_frame",
    #: "polished", "closest_grasp"); absent from EP answers.
    stage: str
    generations: int
    evaluations: int
    elapsed_us: int
    closest: Dict[str, Any]
    optimum: Optimum
    lower_bound: float
    detail: str
    limits_applied: List[LimitApplied]


class GenerationRecord(TypedDict):
    generation: int
    evaluations: int
    population: int
    best_energy: Optional[float]
    best_norm: Optional[float]
    best_normal_norm: Optional[float]
    violation: Optional[float]
    elapsed_ms: float


class JobLinks(TypedDict):
    self: str
    events: str
    load: str
    history: str


#: `GET /v1/jobs/{id}/history` as the server sends it (`loads`, `finished`, ...).
JobHistory = Dict[str, Any]

#: Job states that end a job.
FINISHED_STATES = frozenset({"done", "cancelled", "failed"})


def _opt_float(value: Any) -> Optional[float]:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


@dataclass(frozen=True)
class CandidateError:
    """Why one candidate of a batch was not scored (problem details, as the API's errors)."""

    type: str
    title: str
    status: int
    detail: str
    field: Optional[str] = None

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "CandidateError":
        return cls(
            type=str(data.get("type", "")),
            title=str(data.get("title", "")),
            status=int(data.get("status", 0)),
            detail=str(data.get("detail", "")),
            field=data.get("field"),
        )


@dataclass(frozen=True)
class Result:
    """One candidate's result in a batch: its scores, or its `error`.

    `measures` is the result's grasp-quality measures, as the server sends them, when the
    batch asked for some (else `None`); `contacts` the forces when the batch asked for
    them (`forces=True`); `stage` the stage of an exact candidate's solve that answered
    (as a single solve's answer names it; `None` for the EP and for an error).
    """

    index: int
    status: Optional[str]
    norm: Optional[float]
    normal_norm: Optional[float]
    feasible: bool
    residuals: Optional[Residuals]
    stage: Optional[str]
    contacts: Optional[List[ContactForce]]
    detail: Optional[str]
    measures: Optional[Any]
    error: Optional[CandidateError]
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """Whether the candidate was scored (it may still not hold the load: `feasible`)."""
        return self.error is None

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "Result":
        error = data.get("error")
        return cls(
            index=int(data["index"]),
            status=data.get("status"),
            norm=_opt_float(data.get("norm")),
            normal_norm=_opt_float(data.get("normal_norm")),
            feasible=bool(data.get("feasible", False)),
            residuals=data.get("residuals"),
            stage=data.get("stage"),
            contacts=data.get("contacts"),
            detail=data.get("detail"),
            measures=data.get("measures"),
            error=CandidateError.from_json(error) if isinstance(error, Mapping) else None,
            raw=dict(data),
        )


@dataclass(frozen=True)
class BatchSummary:
    candidates: int
    scored: int
    feasible: int
    errors: int
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "BatchSummary":
        return cls(
            candidates=int(data.get("candidates", 0)),
            scored=int(data.get("scored", 0)),
            feasible=int(data.get("feasible", 0)),
            errors=int(data.get("errors", 0)),
            raw=dict(data),
        )


@dataclass(frozen=True)
class Scores:
    """A whole batch: every result in input order, the ranking (indices, best first)."""

    results: List[Result]
    ranking: List[int]
    summary: BatchSummary
    elapsed_ms: float
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @property
    def best(self) -> Optional[Result]:
        """The best-ranked result, `None` when no candidate holds the load."""
        return self.results[self.ranking[0]] if self.ranking else None

    def ranked(self) -> List[Result]:
        """The ranked results, best first."""
        return [self.results[index] for index in self.ranking]


@dataclass(frozen=True)
class JobSummary:
    """A job as `GET /v1/jobs` lists it."""

    id: str
    state: str
    online: bool
    created_unix_ms: int
    generation: int
    load_version: int
    best_norm: Optional[float]
    links: JobLinks
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @property
    def finished(self) -> bool:
        return self.state in FINISHED_STATES

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "JobSummary":
        return cls(
            id=str(data["id"]),
            state=str(data.get("state", "")),
            online=bool(data.get("online", False)),
            created_unix_ms=int(data.get("created_unix_ms", 0)),
            generation=int(data.get("generation", 0)),
            load_version=int(data.get("load_version", 0)),
            best_norm=_opt_float(data.get("best_norm")),
            links=data.get("links", {}),
            raw=dict(data),
        )


@dataclass(frozen=True)
class Job:
    """A job as `GET /v1/jobs/{id}` (and `POST /v1/jobs`, `DELETE`) shows it."""

    id: str
    state: str
    online: bool
    created_unix_ms: int
    generation: int
    evaluations: int
    load_version: int
    load: Optional[Load]
    problem: Optional[Dict[str, Any]]
    solver: Optional[Dict[str, Any]]
    progress: Optional[GenerationRecord]
    best: Optional[Dict[str, Any]]
    solution: Optional[Solution]
    error: Optional[str]
    limits_applied: Optional[List[LimitApplied]]
    links: JobLinks
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @property
    def finished(self) -> bool:
        """Whether the job has ended (`done`, `cancelled` or `failed`)."""
        return self.state in FINISHED_STATES

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "Job":
        return cls(
            id=str(data["id"]),
            state=str(data.get("state", "")),
            online=bool(data.get("online", False)),
            created_unix_ms=int(data.get("created_unix_ms", 0)),
            generation=int(data.get("generation", 0)),
            evaluations=int(data.get("evaluations", 0)),
            load_version=int(data.get("load_version", 0)),
            load=data.get("load"),
            problem=data.get("problem"),
            solver=data.get("solver"),
            progress=data.get("progress"),
            best=data.get("best"),
            solution=data.get("solution"),
            error=data.get("error"),
            limits_applied=data.get("limits_applied"),
            links=data.get("links", {}),
            raw=dict(data),
        )


@dataclass(frozen=True)
class LoadAccepted:
    """The answer to `PUT /v1/jobs/{id}/load`: the new load's version and exact optimum."""

    load_version: int
    optimum: Solution
    links: JobLinks
    raw: Dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "LoadAccepted":
        return cls(
            load_version=int(data["load_version"]),
            optimum=data.get("optimum", {}),
            links=data.get("links", {}),
            raw=dict(data),
        )


@dataclass(frozen=True)
class Event:
    """One server-sent event of a job's stream.

    `event` is its name (`snapshot`, `progress`, `load`, `converged`, `done`, `lagged`,
    `shutdown`), `id` the job's event sequence number (as text), `data` the parsed JSON
    (the raw text when it is not JSON).
    """

    event: str
    id: Optional[str]
    data: Any

    @property
    def load_version(self) -> Optional[int]:
        """The load version the event is about, when it names one."""
        if isinstance(self.data, Mapping):
            value = self.data.get("load_version")
            if isinstance(value, int):
                return value
        return None

    @property
    def generation(self) -> Optional[int]:
        if isinstance(self.data, Mapping):
            value = self.data.get("generation")
            if isinstance(value, int):
                return value
        return None

    @property
    def solution(self) -> Optional[Solution]:
        """The Solution a `converged` or `done` event carries."""
        if isinstance(self.data, Mapping):
            return self.data.get("solution")
        return None

    @property
    def job(self) -> Optional["Job"]:
        """The job a `snapshot` shows (its `history` is in `data`)."""
        if self.event == "snapshot" and isinstance(self.data, Mapping) and "id" in self.data:
            return Job.from_json(self.data)
        return None


@dataclass(frozen=True)
class Example:
    """An example problem shipped with the server (`GET /v1/examples`)."""

    name: str
    title: str
    contacts: int
    problem: Dict[str, Any]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "Example":
        return cls(
            name=str(data["name"]),
            title=str(data.get("title", "")),
            contacts=int(data.get("contacts", 0)),
            problem=dict(data.get("problem", {})),
        )
