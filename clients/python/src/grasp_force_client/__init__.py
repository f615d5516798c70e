"""A Python client of grasp-force, for grasp planners.

```python
from grasp_force_client import Client

with Client("http://127.0.0.1:8080") as gf:
    solution = gf.solve(problem)                       # POST /v1/solve
    for result in gf.score(candidates):                # POST /v1/batch, streamed
        ...
    job = gf.create_job(problem, online=True, encoding="null_space")
    for event in gf.watch(job):                        # the job's server-sent events
        ...
```
"""

from ._streams import EventStream, ScoreStream
from .client import DEFAULT_URL, Client
from .errors import (
    ClientError,
    Conflict,
    GraspForceError,
    InvalidRequest,
    NotFound,
    ReplicaUnavailable,
    ServerError,
    TransportError,
    Unauthorized,
    Unavailable,
)
from .types import (
    FINISHED_STATES,
    BatchSummary,
    CandidateError,
    Contact,
    ContactForce,
    Event,
    Example,
    Job,
    JobHistory,
    JobSummary,
    Load,
    LoadAccepted,
    Problem,
    Residuals,
    Result,
    Scores,
    Solution,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_URL",
    "FINISHED_STATES",
    "BatchSummary",
    "CandidateError",
    "Client",
    "ClientError",
    "Conflict",
    "Contact",
    "ContactForce",
    "Event",
    "EventStream",
    "Example",
    "GraspForceError",
    "InvalidRequest",
    "Job",
    "JobHistory",
    "JobSummary",
    "Load",
    "LoadAccepted",
    "NotFound",
    "Problem",
    "ReplicaUnavailable",
    "Residuals",
    "Result",
    "ScoreStream",
    "Scores",
    "ServerError",
    "Solution",
    "TransportError",
    "Unauthorized",
    "Unavailable",
    "__version__",
]
