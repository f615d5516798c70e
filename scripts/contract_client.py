"""The client openapi-python-client generated from api/openapi.yaml (run by
scripts/contract-validate.sh), checked whole and against a live server.

    python scripts/contract_client.py GENERATED_DIR SERVER_URL

1. Every object schema of `components.schemas` became a model of the same name (the
   generator drops a schema it cannot read, and everything that refers to it, with only
   a warning), and every operation a module.
2. Its calls parse real answers: a solve (exact and EP), a batch with every measure and
   one bad candidate, a job's creation, state and cancel, and the contract itself. Each
   parsed model is turned back into JSON (`to_dict`) and compared with the raw answer
   the server sent for the same request, so nothing was dropped or misread.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import httpx
import yaml

ROOT = Path(__file__).resolve().parents[1]


def check(condition: bool, what: str) -> None:
    if not condition:
        sys.exit(f"generated client: not so: {what}")


def same(parsed: object, raw: object, what: str) -> None:
    """A parsed model's JSON against the server's: equal, numbers by value."""
    check(json.loads(json.dumps(parsed)) == raw,
          f"{what}: the model's JSON differs from the answer\n  model:  {parsed}\n  answer: {raw}")


def main(generated: Path, url: str) -> None:
    sys.path.insert(0, str(generated))
    package = importlib.import_module("grasp_force_client")
    models = importlib.import_module("grasp_force_client.models")
    spec = yaml.safe_load((ROOT / "api" / "openapi.yaml").read_text())

    # 1. Whole: a model per object schema, a module per operation.
    objects = [name for name, schema in spec["components"]["schemas"].items()
               if schema.get("type") == "object" or "properties" in schema]
    missing = [name for name in objects if not hasattr(models, name)]
    check(not missing, f"a model for every object schema; missing: {missing}")
    operations = [op["operationId"] for path in spec["paths"].values()
                  for method, op in path.items() if isinstance(op, dict) and "operationId" in op]
    api = generated / "grasp_force_client" / "api"
    modules = {p.stem for p in api.rglob("*.py") if p.stem != "__init__"}
    snake = [''.join('_' + c.lower() if c.isupper() else c for c in name) for name in operations]
    check(set(snake) <= modules, f"a module per operation; missing: {set(snake) - modules}")
    print(f"generated client: {len(objects)} models, {len(operations)} operations")

    from grasp_force_client.api.jobs import cancel_job, create_job, get_job
    from grasp_force_client.api.operations import openapi
    from grasp_force_client.api.solve import score_batch, solve
    from grasp_force_client.models import (
        BatchAnswer, BatchError, BatchRequest, BatchScored, ForceClosure, FrictionMargin,
        Job, JobRequest, LoadMargin, Solution, SolveRequest, UnitWrench, WorstCase,
    )

    client = package.Client(base_url=url, timeout=httpx.Timeout(60.0))
    raw = httpx.Client(base_url=url, timeout=60.0)
    example = json.loads((ROOT / "examples" / "paper-ex1-iso.json").read_text())

    # 2a. Solves: exact, and a seeded EP run bounded by generations (bit-reproducible).
    for solver in ({"method": "exact"},
                   {"method": "ep", "encoding": "dual", "seed": 1, "max_generations": 200}):
        request = {"problem": example, "solver": solver}
        parsed = solve.sync(client=client, body=SolveRequest.from_dict(request))
        check(isinstance(parsed, Solution), f"solve {solver} parses as a Solution: {parsed!r}")
        answer = raw.post("/v1/solve", json=request).json()
        mine = parsed.to_dict()
        for timed in (mine, answer):
            timed.pop("elapsed_us")
        same(mine, answer, f"solve {solver}")

    # 2b. A batch: every measure, the forces, and one bad candidate.
    bad = json.loads(json.dumps(example))
    bad["contacts"][1]["normal"] = [0, 0, 0]
    request = {
        "candidates": [example, bad, json.loads((ROOT / "examples" / "paper-ex2-ortho.json").read_text())],
        "solver": {"method": "exact"},
        "measures": ["force_closure", "load_margin", "friction_margin", "worst_case"],
        "loads": [{"force": [0.0, 0.0, -5.0]}, {"force": [1.0, 0.0, -5.0]}],
        "rank_by": "load_margin",
        "forces": True,
    }
    parsed = score_batch.sync(client=client, body=BatchRequest.from_dict(request))
    check(isinstance(parsed, BatchAnswer), f"the batch parses as a BatchAnswer: {parsed!r}")
    kinds = [type(result).__name__ for result in parsed.results]
    check(kinds == ["BatchScored", "BatchError", "BatchScored"], f"the results' kinds: {kinds}")
    first = parsed.results[0]
    assert isinstance(first, BatchScored)
    closure = first.measures.force_closure
    check(isinstance(closure, ForceClosure) and len(closure.wrenches) == 12
          and all(isinstance(w, UnitWrench) for w in closure.wrenches),
          "force_closure and its 12 unit wrenches parse")
    check(isinstance(first.measures.load_margin, LoadMargin)
          and isinstance(first.measures.friction_margin, FrictionMargin)
          and isinstance(first.measures.worst_case, WorstCase), "every measure parses")
    error = parsed.results[1]
    assert isinstance(error, BatchError)
    check(error.error.field == "candidates[1].contacts[1].normal",
          f"the bad candidate's error names its field: {error.error.field}")
    answer = raw.post("/v1/batch", json=request).json()
    mine = parsed.to_dict()
    for timed in (mine, answer):
        timed.pop("elapsed_ms")
    same(mine, answer, "the batch")

    # 2c. A job: created, read, cancelled.
    created = create_job.sync(client=client, body=JobRequest.from_dict(
        {"problem": example, "solver": {"method": "ep", "seed": 1}, "online": True}))
    check(isinstance(created, Job), f"a created job parses as a Job: {created!r}")
    state = get_job.sync(created.id, client=client)
    check(isinstance(state, Job) and state.id == created.id, f"the job's state parses: {state!r}")
    cancelled = cancel_job.sync(created.id, client=client)
    check(isinstance(cancelled, Job), f"a cancel's answer parses as a Job: {cancelled!r}")

    # 2d. The contract as text, as the server sent it.
    document = openapi.sync(client=client)
    check(document == raw.get("/v1/openapi.yaml").text and document.startswith("openapi:"),
          "GET /v1/openapi.yaml comes back as the YAML text")
    print("generated client: solve, batch, jobs and the contract parse the server's answers")


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
