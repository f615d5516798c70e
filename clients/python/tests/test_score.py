"""score (streamed NDJSON) and score_all (one JSON answer) against the live server."""

from __future__ import annotations

import math
import random
import time

import httpx
import pytest

from grasp_force_client import Client, InvalidRequest, Result, ScoreStream
from support import mixed_candidates, opposite_faces_grasp, unbalanced_wrench

IN_FLIGHT = "grasp_force_batch_candidates_in_flight"
# The exact solver's process-wide counts (labelled series): every candidate's solve adds
# to them, whether its result is read or not.
#: The exact solve's stages, as the spec's `Stage` names them.
EXACT_STAGES = {
    "newton",
    "warm_newton",
    "prepared_grasp",
    "interior_point",
    "standard_tolerances",
    "refined_frame",
    "polished",
    "closest_grasp",
}
SOLVER_WORK = ("grasp_force_newton_solves_total{", "grasp_force_structured_programs_total{")


def candidates_with_bad_ones(seed: int, count: int):
    candidates = mixed_candidates(seed, count)
    candidates[5]["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    candidates[11] = "not a problem"
    del candidates[17]["load"]
    return candidates


def assert_ranking(results, ranking, key: str) -> None:
    """The ranking is every feasible result, smallest key first, ties by index."""
    expected = sorted(
        (getattr(r, key), r.index) for r in results if r.ok and r.feasible
    )
    assert ranking == [index for _, index in expected]
    keys = [getattr(results[i], key) for i in ranking]
    assert keys == sorted(keys)


def test_streamed_and_json_answers_agree(gf: Client) -> None:
    candidates = candidates_with_bad_ones(seed=11, count=60)
    scores = gf.score_all(candidates)
    assert [r.index for r in scores.results] == list(range(len(candidates)))

    with gf.score(candidates) as stream:
        streamed = list(stream)
        assert stream.ranking is not None and stream.summary is not None
        ranking, summary = stream.ranking, stream.summary
    assert sorted(r.index for r in streamed) == list(range(len(candidates)))
    by_index = {r.index: r for r in streamed}
    for result in scores.results:
        other = by_index[result.index]
        assert (other.status, other.feasible, other.error, other.stage) == (
            result.status,
            result.feasible,
            result.error,
            result.stage,
        )
        if result.ok:
            assert other.norm == pytest.approx(result.norm, rel=1e-12)
            assert other.normal_norm == pytest.approx(result.normal_norm, rel=1e-12)
    assert ranking == scores.ranking
    assert summary == scores.summary

    assert_ranking(scores.results, scores.ranking, "norm")
    feasible = [r for r in scores.results if r.ok and r.feasible]
    infeasible = [r for r in scores.results if r.ok and not r.feasible]
    # The sampler makes both kinds: the ranking has something to leave out.
    assert feasible and infeasible
    assert all(r.status == "infeasible" for r in infeasible)
    # Every scored candidate (the batch's default method is exact) names the stage of
    # its solve that answered, as a single solve does: the closest grasp's when infeasible.
    assert all(r.stage == "closest_grasp" for r in infeasible)
    assert all(r.stage in EXACT_STAGES for r in feasible)
    assert all(r.stage is None for r in scores.results if not r.ok)
    assert scores.best is not None and scores.best.index == scores.ranking[0]
    assert scores.best.norm == min(r.norm for r in feasible)
    assert [r.index for r in scores.ranked()] == scores.ranking
    assert summary.candidates == len(candidates)
    assert summary.errors == 3
    assert summary.scored == len(candidates) - 3
    assert summary.feasible == len(feasible)


def test_a_bad_candidate_is_an_error_result_naming_its_path(gf: Client) -> None:
    candidates = candidates_with_bad_ones(seed=12, count=20)
    results = {r.index: r for r in gf.score(candidates)}
    errors = {index: r.error for index, r in results.items() if not r.ok}
    assert set(errors) == {5, 11, 17}
    assert errors[5].field == "candidates[5].contacts[0].normal"
    assert errors[11].field == "candidates[11]"
    assert errors[17].field == "candidates[17].load"
    for index, error in errors.items():
        assert error.status == 422
        assert error.type == "urn:grasp-force:problem:invalid-request"
        assert error.detail.startswith(f"{error.field}:")
        assert results[index].status is None and results[index].norm is None
    assert all(r.ok for index, r in results.items() if index not in errors)


def test_rank_by_normal_norm_and_forces(gf: Client) -> None:
    candidates = mixed_candidates(seed=13, count=40)
    scores = gf.score_all(candidates, rank_by="normal_norm", forces=True)
    assert_ranking(scores.results, scores.ranking, "normal_norm")
    by_norm = gf.score_all(candidates)
    assert_ranking(by_norm.results, by_norm.ranking, "norm")
    assert all(r.contacts is None for r in by_norm.results)
    for candidate, result in zip(candidates, scores.results):
        assert result.contacts is not None
        if result.status == "infeasible":
            # As in a Solution: no forces hold it (the closest grasp is not in a result).
            assert result.contacts == []
            continue
        assert len(result.contacts) == len(candidate["contacts"])
        if result.feasible:
            forces = [c["force"] for c in result.contacts]
            weight = math.hypot(*candidate["load"]["force"])
            wrench = unbalanced_wrench(candidate, forces)
            assert math.hypot(*wrench[:3]) <= 1e-7 * weight
            # Moments on a 0.1-sized box: compare over the box's size.
            assert math.hypot(*wrench[3:]) <= 1e-7 * weight * 0.2


def epsilon_support(candidate, direction, each_contact: bool) -> float:
    """The closed form of docs/quality.md, computed here from the candidate alone:
    h_i(u) = max(0, a_n + |(mu a_t1, mu a_t2)|), a = G_i^T u in the grasp's frame."""
    contacts = candidate["contacts"]
    count = len(contacts)
    centre = [sum(c["position"][k] for c in contacts) / count for k in range(3)]
    length = max(math.dist(c["position"], centre) for c in contacts)

    def cross(a, b):
        return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

    def unit(v):
        size = math.hypot(*v)
        return [x / size for x in v]

    values = []
    for contact in contacts:
        normal = unit(contact["normal"])
        # Isotropic friction: any tangent pair spans the same cone.
        helper = [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0]
        tangent = unit(cross(normal, helper))
        bitangent = cross(normal, tangent)
        arm = [(contact["position"][k] - centre[k]) / length for k in range(3)]
        a = [
            sum(axis[k] * direction[k] for k in range(3))
            + sum(m * d for m, d in zip(cross(arm, axis), direction[3:]))
            for axis in (normal, tangent, bitangent)
        ]
        mu = contact["friction"]
        values.append(max(0.0, a[0] + mu * math.hypot(a[1], a[2])))
    return sum(values) if each_contact else max(values)


@pytest.mark.parametrize("measure", ["epsilon_l1", "epsilon_linf"])
def test_rank_by_epsilon_largest_certified_first_with_checkable_brackets(
    gf: Client, measure: str
) -> None:
    candidates = mixed_candidates(seed=16, count=24)
    scores = gf.score_all(candidates, rank_by=measure, epsilon_tolerance=1e-4)
    measured = [r for r in scores.results if r.ok and r.feasible and measure in (r.measures or {})]
    # As the spec says: an `inaccurate` epsilon (no proved bracket) is not ranked.
    ranked = [r for r in measured if r.measures[measure]["status"] != "inaccurate"]
    expected = sorted(ranked, key=lambda r: (-r.measures[measure]["value"], r.index))
    assert scores.ranking == [r.index for r in expected]
    for result in measured:
        epsilon = result.measures[measure]
        assert epsilon["value"] == epsilon["lower"] <= epsilon["upper"]
        if epsilon["status"] == "inaccurate":
            # Nothing proved, nothing claimed: the radius certainly inside is 0.
            assert epsilon["value"] == 0.0 and epsilon["width"] == 1.0
        elif epsilon["status"] == "bracketed":
            assert epsilon["width"] <= 1e-4
            support = epsilon_support(
                candidates[result.index], epsilon["direction"], measure == "epsilon_linf"
            )
            assert support == pytest.approx(epsilon["upper"], rel=1e-9, abs=1e-12)
        else:
            assert epsilon["status"] == "not_closure" and epsilon["value"] == 0.0
            assert "certificate" in epsilon


def test_collect_gives_input_order_like_score_all(gf: Client) -> None:
    candidates = mixed_candidates(seed=14, count=30)
    collected = gf.score(candidates, solver={"method": "exact", "objective": "normal"}).collect()
    scores = gf.score_all(candidates, solver={"method": "exact", "objective": "normal"})
    assert [r.index for r in collected.results] == list(range(30))
    assert collected.ranking == scores.ranking
    assert [r.status for r in collected.results] == [r.status for r in scores.results]
    assert [r.normal_norm for r in collected.results] == pytest.approx(
        [r.normal_norm for r in scores.results], rel=1e-12
    )


@pytest.mark.parametrize(
    "body, field",
    [
        ({"rank_by": "sideways"}, "rank_by"),
        ({"solver": {"method": "simplex"}}, "solver.method"),
        ({"solver": {"population": 1.5}}, "solver.population"),
        ({"measures": ["epsilon_l1"], "epsilon_tolerance": 0.5}, "epsilon_tolerance"),
    ],
)
def test_a_bad_envelope_raises_with_its_field(gf: Client, body, field) -> None:
    candidates = mixed_candidates(seed=15, count=3)
    with pytest.raises(InvalidRequest) as streamed:
        gf.score(candidates, **body)
    with pytest.raises(InvalidRequest) as whole:
        gf.score_all(candidates, **body)
    for caught in (streamed, whole):
        assert caught.value.status == 422
        assert caught.value.field == field
        assert caught.value.detail.startswith(f"{field}:")


def test_no_candidates_raises(gf: Client) -> None:
    with pytest.raises(InvalidRequest) as caught:
        gf.score([])
    assert caught.value.field == "candidates"


def big_batch():
    rng = random.Random(2024)
    return [opposite_faces_grasp(rng, 32) for _ in range(2000)]


# Each big-batch candidate also asks for force closure (a dozen solves): a plain exact
# solve of 32 contacts takes some 60 us since the server's Newton steps on the dual came
# first, and the whole batch would end in about as long as a client takes to leave it.
BIG_MEASURES = ["force_closure"]


def solver_work(server) -> float:
    """The exact solver's work so far: its Newton solves and programs, every outcome."""
    headers = {"authorization": f"Bearer {server.token}"} if server.token else {}
    text = httpx.get(f"{server.url}/metrics", headers=headers, timeout=30).text
    return sum(float(line.split()[-1]) for line in text.splitlines() if line.startswith(SOLVER_WORK))


def wait_for_zero(server, metric: str, timeout: float) -> float:
    """Seconds until the server's gauge `metric` reads 0."""
    started = time.monotonic()
    while server.metric(metric) != 0:
        assert time.monotonic() - started < timeout, f"{metric} stayed above 0"
        time.sleep(0.02)
    return time.monotonic() - started


@pytest.fixture(scope="module")
def full_batch(server) -> tuple[float, float]:
    """How long the big batch runs on after its first result when read to its end, and
    the solver work (`solver_work`) it does."""
    candidates = big_batch()
    work_before = solver_work(server)
    with server.client() as gf:
        stream = gf.score(candidates, measures=BIG_MEASURES)
        first = next(stream)
        started = time.monotonic()
        rest = list(stream)
        seconds = time.monotonic() - started
        assert 1 + len(rest) == 2000
        assert stream.summary is not None and stream.summary.scored == 2000
        assert isinstance(first, Result)
    assert server.metric(IN_FLIGHT) == 0
    work = solver_work(server) - work_before
    assert work >= 2000, work
    return seconds, work


@pytest.mark.parametrize("leave", ["close", "with", "break"])
def test_leaving_a_stream_early_stops_the_batch(server, full_batch, leave) -> None:
    full_seconds, full_work = full_batch
    candidates = big_batch()
    work_before = solver_work(server)
    with server.client() as gf:
        if leave == "break":
            # No name holds the stream: leaving the loop drops it, which closes it.
            for result in gf.score(candidates, measures=BIG_MEASURES):
                assert result.ok
                assert server.metric(IN_FLIGHT) >= 2000
                break
        elif leave == "with":
            with gf.score(candidates, measures=BIG_MEASURES) as stream:
                assert next(stream).ok
                assert server.metric(IN_FLIGHT) >= 2000
            assert stream.closed
        else:
            stream = gf.score(candidates, measures=BIG_MEASURES)
            assert next(stream).ok
            assert server.metric(IN_FLIGHT) >= 2000
            stream.close()
            assert stream.closed
            # A closed stream yields nothing more.
            assert list(stream) == []
        dropped = wait_for_zero(server, IN_FLIGHT, timeout=max(30.0, 2 * full_seconds))
    wait_for_zero(server, "grasp_force_workers_busy", timeout=max(30.0, 2 * full_seconds))
    # Stopped, not finished: counts, not durations (two durations of a loaded machine
    # compared can fail by luck). Read to its end, the batch's solves did `full_work` of
    # the solver's counted work; left after its first result, the server stops it within
    # a few of its 2 ms flushes, a small share of that.
    work = solver_work(server) - work_before
    print(f"let go after {dropped:.3f} s, {work:.0f} of the whole batch's {full_work:.0f} "
          f"solver counts done (the whole batch takes {full_seconds:.3f} s)")
    assert work < full_work / 2, (work, full_work)


def test_a_stream_is_a_score_stream(gf: Client) -> None:
    stream = gf.score(mixed_candidates(seed=16, count=2))
    assert isinstance(stream, ScoreStream)
    assert stream.ranking is None  # not before the closing line
    assert len(list(stream)) == 2
    assert stream.received == 2 and stream.ranking is not None and stream.closed
