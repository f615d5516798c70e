"""Soft fingers, force limits and frictionless contacts through the client (issue 26):
the shipped soft pinch, checked here from the answer's own numbers."""

from __future__ import annotations

import copy
import math

import pytest

from grasp_force_client import Client, InvalidRequest
from support import example, unbalanced_wrench


def norm(values):
    return math.sqrt(sum(v * v for v in values))


def unit(values):
    size = norm(values)
    return [v / size for v in values]


def grasp_length(problem) -> float:
    """The farthest contact's distance from the mean contact position."""
    positions = [c["position"] for c in problem["contacts"]]
    centre = [sum(p[k] for p in positions) / len(positions) for k in range(3)]
    return max(norm([p[k] - centre[k] for k in range(3)]) for p in positions)


def test_the_soft_pinch_holds_its_torque_with_torsion_inside_the_soft_cone(gf: Client) -> None:
    problem = example("soft-pinch")
    solution = gf.solve(problem, method="exact")
    assert solution["status"] == "optimal" and solution["feasible"] is True
    scale = norm(problem["load"]["force"])
    forces = [answer["force"] for answer in solution["contacts"]]
    wrench = unbalanced_wrench(problem, forces)
    # The torsions' moments, tau_n along each normal, complete the balance.
    for contact, answer in zip(problem["contacts"], solution["contacts"]):
        assert "torsion" in answer, "a soft finger reports its torsion"
        n = unit(contact["normal"])
        for k in range(3):
            wrench[3 + k] += answer["torsion"] * n[k]
    length = grasp_length(problem)
    assert norm(wrench[:3]) <= 1e-7 * scale
    assert norm(wrench[3:]) <= 1e-7 * scale * length
    total = 0.0
    for contact, answer in zip(problem["contacts"], solution["contacts"]):
        mu, gamma = contact["friction"], contact["torsional_friction"]
        t1, t2 = answer["tangential"]
        r_n, tau = answer["normal_force"], answer["torsion"]
        assert math.hypot(t1 / mu, t2 / mu, tau / gamma) <= r_n * (1 + 1e-7) + 1e-12
        assert r_n <= contact["max_normal_force"] * (1 + 1e-9)
        assert abs(tau) > 1e-3 * gamma * r_n, "the torque is held by torsion"
        total += r_n**2 + t1**2 + t2**2 + (tau / length) ** 2
    # The objective `total` counts the torsion over the grasp's length.
    assert solution["norm"] == pytest.approx(math.sqrt(total), rel=1e-9)


def test_point_contacts_cannot_hold_the_pinch_and_say_why(gf: Client) -> None:
    problem = example("soft-pinch")
    for contact in problem["contacts"]:
        del contact["torsional_friction"]
    solution = gf.solve(problem, method="exact")
    assert solution["status"] == "infeasible" and solution["feasible"] is False
    certificate = solution["closest"]["certificate"]
    # The certificate's direction has a moment about the pinch axis (x): the one
    # wrench two antipodal point contacts cannot produce.
    direction = certificate["direction"]
    assert abs(direction[3]) > 0.5 * norm(direction)


def test_the_default_ep_reaches_the_soft_optimum(gf: Client) -> None:
    problem = example("soft-pinch")
    solution = gf.solve(problem, method="ep", seed=1, time_limit_ms=5000)
    assert solution["feasible"] is True
    assert solution["optimum"]["gap"] <= 1e-6
    assert all("torsion" in answer for answer in solution["contacts"])


def test_a_frictionless_palm_carries_the_weight_and_its_errors_are_named(gf: Client) -> None:
    problem = example("soft-pinch")
    # A palm under the object: frictionless, it can only push up, and it takes part of
    # the weight off the fingers, which still twist to hold the torque.
    palm = {"position": [0.0, 0.0, -0.02], "normal": [0.0, 0.0, 1.0], "friction": 0}
    problem["contacts"].append(palm)
    solution = gf.solve(problem, method="exact")
    assert solution["status"] == "optimal" and solution["feasible"] is True
    answer = solution["contacts"][2]
    assert "torsion" not in answer
    assert norm(answer["tangential"]) <= 1e-9 * answer["normal_force"]
    assert answer["normal_force"] > 0 and answer["force"][2] == pytest.approx(answer["normal_force"])
    assert norm(answer["force"][:2]) <= 1e-9 * answer["normal_force"]
    refused = copy.deepcopy(problem)
    refused["contacts"][2]["torsional_friction"] = 0.005
    with pytest.raises(InvalidRequest) as error:
        gf.solve(refused, method="exact")
    assert error.value.field == "problem.contacts[2].torsional_friction"
