"""A server started with a token: refused without it, served with it."""

from __future__ import annotations

import pytest

from grasp_force_client import Client, ClientError, Unauthorized
from support import example, mixed_candidates


def assert_unauthorized(caught) -> None:
    error = caught.value
    assert isinstance(error, ClientError)
    assert error.status == 401
    assert error.slug == "unauthorized"
    assert error.detail


@pytest.mark.parametrize("token", [None, "not-the-token"])
def test_without_the_token_every_call_is_unauthorized(token_server, token) -> None:
    with Client(token_server.url, token=token, timeout=30) as gf:
        with pytest.raises(Unauthorized) as caught:
            gf.solve(example("paper-ex1-iso"))
        assert_unauthorized(caught)
        with pytest.raises(Unauthorized) as caught:
            gf.score(mixed_candidates(seed=1, count=2))
        assert_unauthorized(caught)
        with pytest.raises(Unauthorized) as caught:
            gf.create_job(example("paper-ex1-iso"))
        assert_unauthorized(caught)
        with pytest.raises(Unauthorized) as caught:
            gf.watch("0123456789abcdef")
        assert_unauthorized(caught)
        with pytest.raises(Unauthorized):
            list(gf.jobs())
        with pytest.raises(Unauthorized):
            gf.examples()
        # The health checks need no token.
        assert gf.ready()


def test_with_the_token_it_works(token_server) -> None:
    with token_server.client() as gf:
        solution = gf.solve(example("paper-ex1-iso"))
        assert solution["status"] == "optimal"
        scores = gf.score(mixed_candidates(seed=2, count=10)).collect()
        assert scores.summary.candidates == 10 and scores.summary.errors == 0
        job = gf.create_job(example("paper-ex1-iso"), seed=5)
        events = list(gf.watch(job))
        assert events[-1].event == "done" and events[-1].data["state"] == "done"
        assert job.id in {s.id for s in gf.jobs()}
        assert [e.name for e in gf.examples()]
