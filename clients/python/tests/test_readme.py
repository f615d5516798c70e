"""The README's self-contained examples (the Python blocks that start with an import)
run against the live server."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from support import REPO

README = Path(__file__).resolve().parents[1] / "README.md"


def blocks():
    text = README.read_text()
    found = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    return [block for block in found if block.startswith(("import ", "from "))]


def test_the_readme_has_runnable_blocks() -> None:
    assert len(blocks()) == 2


@pytest.mark.parametrize("index", range(2))
def test_a_readme_block_runs(server, index) -> None:
    code = blocks()[index].replace("http://127.0.0.1:8080", server.url)
    env = dict(os.environ, GRASP_FORCE_URL=server.url)
    env.pop("GRASP_FORCE_TOKEN", None)
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout
    if "def sample_grasp" in code:
        held = re.search(r"(\d+) of 500 candidates hold the load", out)
        assert held and 0 < int(held.group(1)) < 500, out
        assert "bad candidate" not in out
        converged = re.search(r"converged: norm ([0-9.]+), gap ([0-9.e+-]+)", out)
        optimum = re.search(r"load 1: exact optimum ([0-9.]+)", out)
        again = re.search(r"re-converged: norm ([0-9.]+)", out)
        assert converged and optimum and again, out
        assert float(converged.group(2)) < 1e-3
        # Under the heavier load the optimum grows with it (the same directions, scaled).
        assert float(optimum.group(1)) > float(converged.group(1))
        assert float(again.group(1)) == pytest.approx(float(optimum.group(1)), rel=1e-3)
    else:
        lines = out.splitlines()
        assert lines[0].startswith("optimal ") and lines[0].endswith(" True")
        assert lines[-1].startswith("422 invalid-request problem.contacts problem.contacts:")
