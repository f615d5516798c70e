"""solve, examples and errors against the live server."""

from __future__ import annotations

import math

import httpx
import numpy as np
import pytest

from grasp_force_client import (
    Client,
    ClientError,
    GraspForceError,
    InvalidRequest,
    NotFound,
    TransportError,
)
from support import example, free_port, unbalanced_wrench


def norm(values):
    return math.sqrt(sum(v * v for v in values))


def test_solve_matches_the_raw_api_and_balances_the_load(gf: Client, server) -> None:
    problem = example("paper-ex1-iso")
    solution = gf.solve(problem, method="exact")
    raw = httpx.post(
        f"{server.url}/v1/solve", json={"problem": problem, "solver": {"method": "exact"}}
    ).json()
    raw.pop("elapsed_us")
    got = dict(solution)
    got.pop("elapsed_us")
    assert got == raw
    assert solution["status"] == "optimal" and solution["feasible"] is True
    assert solution["lower_bound"] <= solution["norm"]
    # The answer names the stage of the exact solve that answered: here the Newton
    # steps on the dual (objective total, friction cones), the first stage.
    assert solution["stage"] == "newton"

    # Checked here, from the forces alone: equilibrium, each friction cone, the norm.
    forces = [contact["force"] for contact in solution["contacts"]]
    assert len(forces) == len(problem["contacts"])
    scale = norm(problem["load"]["force"])
    assert norm(unbalanced_wrench(problem, forces)) <= 1e-7 * scale
    for contact, answer in zip(problem["contacts"], solution["contacts"]):
        mu = contact["friction"]
        assert answer["normal_force"] >= 0
        assert norm(answer["tangential"]) <= mu * answer["normal_force"] * (1 + 1e-7) + 1e-12
    components = [
        x for a in solution["contacts"] for x in [a["normal_force"], *a["tangential"]]
    ]
    assert solution["norm"] == pytest.approx(norm(components), rel=1e-9)


def test_solve_takes_the_solver_as_keywords_or_a_mapping(gf: Client) -> None:
    problem = example("paper-ex2-iso")
    by_keywords = gf.solve(problem, method="ep", encoding="dual", seed=7, time_limit_ms=None)
    by_mapping = gf.solve(problem, {"method": "ep", "encoding": "dual", "seed": 7})
    assert by_keywords["method"] == "ep" and by_keywords["encoding"] == "dual"
    # Seeded: the same run bit for bit (the wall clock did not stop either).
    assert by_keywords["norm"] == by_mapping["norm"]
    assert by_keywords["generations"] == by_mapping["generations"]
    optimum = by_keywords["optimum"]
    assert optimum["of"] == "norm"
    assert by_keywords["norm"] >= optimum["lower_bound"] * (1 - 1e-9)
    assert optimum["gap"] == pytest.approx(
        (by_keywords["norm"] - optimum["norm"]) / optimum["norm"], rel=1e-6, abs=1e-12
    )


def test_an_infeasible_problem_is_an_answer_not_an_error(gf: Client) -> None:
    problem = example("paper-ex1-iso")
    # Every finger pushes along +x: nothing balances a load along +x as well.
    problem["contacts"] = [
        {"position": c["position"], "normal": [1.0, 0.0, 0.0], "friction": 0.5}
        for c in problem["contacts"]
    ]
    problem["load"] = {"force": [5.0, 0.0, 0.0]}
    solution = gf.solve(problem)
    assert solution["status"] == "infeasible"
    assert solution["feasible"] is False
    assert solution["closest"]["residual"] > 0


def test_a_bad_solver_field_raises_with_its_path(gf: Client) -> None:
    with pytest.raises(InvalidRequest) as caught:
        gf.solve(example("paper-ex1-iso"), method="simplex")
    error = caught.value
    assert isinstance(error, ClientError) and isinstance(error, GraspForceError)
    assert error.status == 422
    assert error.slug == "invalid-request"
    assert error.type == "urn:grasp-force:problem:invalid-request"
    assert error.field == "solver.method"
    assert "simplex" in error.detail
    assert error.problem["field"] == "solver.method"


def test_a_bad_problem_raises_with_its_path(gf: Client) -> None:
    problem = example("paper-ex1-iso")
    problem["contacts"][1]["normal"] = [0, 0, 0]
    with pytest.raises(InvalidRequest) as caught:
        gf.solve(problem)
    assert caught.value.field == "problem.contacts[1].normal"
    assert caught.value.detail.startswith("problem.contacts[1].normal:")


def test_an_unknown_job_is_not_found(gf: Client) -> None:
    with pytest.raises(NotFound) as caught:
        gf.job("0123456789abcdef")
    assert caught.value.status == 404
    assert caught.value.slug == "job-not-found"


def test_no_server_is_a_transport_error() -> None:
    port = free_port()  # nothing listens there now
    with Client(f"http://127.0.0.1:{port}", timeout=5) as client:
        with pytest.raises(TransportError) as caught:
            client.solve(example("paper-ex1-iso"))
        with pytest.raises(GraspForceError):
            client.score([example("paper-ex1-iso")])
    assert caught.value.status is None
    assert isinstance(caught.value.__cause__, httpx.TransportError)


def test_examples_are_the_shipped_problems(gf: Client) -> None:
    examples = {item.name: item for item in gf.examples()}
    assert {"paper-ex1-iso", "paper-ex2-ortho", "grasp-16"} <= set(examples)
    for name, item in examples.items():
        assert item.problem == example(name)
        assert item.contacts == len(item.problem["contacts"])
        assert item.title


def test_a_problem_of_numpy_arrays_gets_the_answer_of_its_lists(gf: Client) -> None:
    problem = example("paper-ex2-ortho")
    as_arrays = {
        "contacts": [
            {key: np.asarray(value) if isinstance(value, list) else value
             for key, value in contact.items()}
            for contact in problem["contacts"]
        ],
        "load": {key: np.asarray(value) for key, value in problem["load"].items()},
    }
    assert isinstance(as_arrays["load"]["force"], np.ndarray)
    by_lists = gf.solve(problem, method="ep", encoding="dual", seed=5, max_generations=50)
    by_arrays = gf.solve(as_arrays, method="ep", encoding="dual", seed=np.int64(5),
                         max_generations=np.int64(50))
    # The same request on the wire: the seeded run bit for bit.
    for key in ("status", "norm", "generations", "evaluations", "contacts"):
        assert by_arrays[key] == by_lists[key], key
    # A batch of such candidates, and the load of a job, as arrays too.
    scores = gf.score_all([as_arrays, problem], solver={"method": "exact"})
    assert [r.norm for r in scores.results][0] == scores.results[1].norm
    job = gf.create_job(as_arrays, online=True, seed=1)
    try:
        accepted = gf.set_load(job, np.array([0.0, 0.0, -7.0]))
        assert accepted.load_version == 1
    finally:
        gf.cancel(job)
