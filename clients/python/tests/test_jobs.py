"""Jobs: create, watch (server-sent events), set_load, history, list, cancel."""

from __future__ import annotations

import time

import pytest

from grasp_force_client import Client, Conflict, Event, InvalidRequest, Job, NotFound
from support import example

NEW_LOAD = {"force": [0.0, 2.0, -12.0]}


def next_event(stream, name: str, load_version=None, seen=None) -> Event:
    """Reads the stream until an event `name` (of `load_version`, when given)."""
    for event in stream:
        if seen is not None:
            seen.append(event)
        if event.event == name and (load_version is None or event.load_version == load_version):
            return event
        assert event.event not in ("done", "shutdown"), f"the stream ended with {event}"
    raise AssertionError(f"the stream ended before {name}")


def wait_state(gf: Client, job: Job, states, timeout: float = 30.0) -> Job:
    deadline = time.monotonic() + timeout
    while True:
        current = gf.job(job)
        if current.state in states:
            return current
        assert time.monotonic() < deadline, f"the job stayed {current.state}"
        time.sleep(0.05)


def test_an_online_job_converges_takes_a_new_load_and_is_cancelled(gf: Client) -> None:
    problem = example("grasp-16")
    job = gf.create_job(problem, online=True, method="ep", encoding="null_space", seed=1)
    assert job.online and job.state in ("queued", "running")
    assert job.solver is not None and job.solver["encoding"] == "null_space"
    assert job.links["self"] == f"/v1/jobs/{job.id}"

    seen: list = []
    with gf.watch(job, every=50) as stream:
        snapshot = next(stream)
        assert snapshot.event == "snapshot"
        assert snapshot.data["id"] == job.id and "history" in snapshot.data
        assert snapshot.job is not None and snapshot.job.id == job.id
        assert snapshot.job.state in ("queued", "running") and snapshot.job.load_version == 0
        converged = next_event(stream, "converged", load_version=0, seen=seen)
        solution = converged.solution
        assert solution is not None and solution["feasible"] is True
        assert solution["status"] == "converged"
        optimum = solution["optimum"]
        # The EP's answer against its certified optimum.
        assert solution["norm"] >= optimum["lower_bound"] * (1 - 1e-9)
        assert -1e-9 <= optimum["gap"] < 1e-3

        parked = wait_state(gf, job, ("converged",))
        assert parked.load_version == 0 and parked.best is not None

        accepted = gf.set_load(job, **NEW_LOAD)
        assert accepted.load_version == 1
        assert accepted.optimum["status"] == "optimal"
        # The optimum the PUT answers is the exact solve of the new load.
        exact = gf.solve(dict(problem, load=NEW_LOAD), method="exact")
        assert accepted.optimum["norm"] == pytest.approx(exact["norm"], rel=1e-9)

        load = next_event(stream, "load", seen=seen)
        assert load.load_version == 1
        assert load.data["load"]["force"] == NEW_LOAD["force"]
        assert load.data["optimum"]["norm"] == pytest.approx(accepted.optimum["norm"], rel=1e-12)

        again = next_event(stream, "converged", load_version=1, seen=seen)
        assert again.solution is not None and again.solution["feasible"] is True
        assert again.solution["norm"] >= accepted.optimum["norm"] * (1 - 1e-7)
        assert again.solution["norm"] <= accepted.optimum["norm"] * (1 + 1e-3)

        progress = [e for e in seen if e.event == "progress"]
        assert progress, "no progress events"
        assert all(e.load_version in (0, 1) for e in progress)
        generations = [e.generation for e in progress if e.load_version == 1]
        assert generations == sorted(generations)
        ids = [int(e.id) for e in seen if e.id is not None]
        assert ids == sorted(ids) and stream.last_event_id == str(ids[-1])

        history = gf.history(job)
        assert [entry["load_version"] for entry in history["loads"]] == [0, 1]
        assert history["loads"][1]["optimum"]["norm"] == pytest.approx(
            accepted.optimum["norm"], rel=1e-12
        )
        assert history["loads"][0]["converged"]["norm"] == pytest.approx(solution["norm"])

        cancelled = gf.cancel(job)
        assert cancelled.state in ("cancelled", "cancelling")
        done = next_event(stream, "done")
        assert done.data["state"] == "cancelled"
        assert stream.ended_by is done
        assert list(stream) == []  # the stream ends after done
        assert stream.closed

    assert wait_state(gf, job, ("cancelled",)).finished
    with pytest.raises(Conflict) as caught:
        gf.set_load(job, **NEW_LOAD)
    assert caught.value.status == 409 and caught.value.slug == "job-finished"
    with pytest.raises(Conflict):
        gf.cancel(job)
    # After the finished job's `done`, a watcher resuming from it gets nothing more.
    assert list(gf.watch(job, last_event_id=done.id)) == []


def test_a_finished_job_replays_its_end(gf: Client) -> None:
    job = gf.create_job(example("paper-ex1-iso"), seed=3)
    assert not job.online
    events = list(gf.watch(job))
    assert events[0].event == "snapshot"
    assert events[-1].event == "done"
    assert events[-1].data["state"] == "done"
    final = gf.job(job)
    assert final.state == "done" and final.solution is not None
    assert final.solution["norm"] == events[-1].solution["norm"]


def test_jobs_lists_every_page(gf: Client) -> None:
    created = [gf.create_job(example("paper-ex1-iso"), seed=seed) for seed in (11, 12, 13)]
    for job in created:
        wait_state(gf, job, ("done",))
    ids = [summary.id for summary in gf.jobs(state="done", page_size=1)]
    assert len(ids) == len(set(ids)), "a job listed twice"
    assert {job.id for job in created} <= set(ids)
    # Newest first.
    positions = [ids.index(job.id) for job in created]
    assert positions == sorted(positions, reverse=True)
    listed = {s.id: s for s in gf.jobs(["done", "cancelled"], page_size=2)}
    assert {job.id for job in created} <= set(listed)
    assert all(s.state in ("done", "cancelled") for s in listed.values())
    assert listed[created[0].id].best_norm == pytest.approx(gf.job(created[0]).solution["norm"])
    running = {s.id for s in gf.jobs(state="running")}
    assert not running & {job.id for job in created}


def test_job_errors(gf: Client) -> None:
    with pytest.raises(InvalidRequest) as caught:
        gf.create_job(example("paper-ex1-iso"), method="exact")
    assert caught.value.field == "solver.method"
    with pytest.raises(InvalidRequest) as caught:
        list(gf.jobs(state="sleeping"))
    assert caught.value.status == 422 and caught.value.field == "state"
    with pytest.raises(NotFound):
        gf.watch("ffffffffffffffff")
    with pytest.raises(NotFound):
        gf.set_load("ffffffffffffffff", [0, 0, -1])
