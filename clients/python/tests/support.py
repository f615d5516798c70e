"""Helpers of the tests: candidate grasps on a box (seeded), the repository's examples,
an independent equilibrium check, a free port.

A contact lies on a face of the box `[-hx, hx] x [-hy, hy] x [-hz, hz]` with the face's
inward normal (the direction the finger pushes). Contacts on opposite faces can squeeze
the box and hold a load by friction; contacts on one side only cannot.
"""

from __future__ import annotations

import json
import random
import socket
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

REPO = Path(__file__).resolve().parents[3]

# The outward normal of each face, as (axis, sign).
FACES: Tuple[Tuple[int, float], ...] = (
    (0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)
)


def contact_on(
    rng: random.Random, half: Sequence[float], face: Tuple[int, float], mu: float
) -> Dict[str, Any]:
    axis, sign = face
    position = [rng.uniform(-h, h) * 0.9 for h in half]
    position[axis] = sign * half[axis]
    normal = [0.0, 0.0, 0.0]
    normal[axis] = -sign
    return {"position": position, "normal": normal, "friction": mu}


def box_grasp(
    rng: random.Random,
    contacts: int,
    *,
    half: Sequence[float] = (0.05, 0.08, 0.12),
    faces: Optional[Sequence[Tuple[int, float]]] = None,
    mass: float = 1.0,
) -> Dict[str, Any]:
    """A problem: `contacts` contacts on the given faces (default any), gravity on the
    box's mass at a point near its centre."""
    mu = rng.uniform(0.3, 0.8)
    points = [
        contact_on(rng, half, faces[i % len(faces)] if faces else rng.choice(FACES), mu)
        for i in range(contacts)
    ]
    centre = [rng.uniform(-0.2, 0.2) * h for h in half]
    return {
        "contacts": points,
        "load": {"force": [0.0, 0.0, -9.81 * mass], "point": centre},
    }


def opposite_faces_grasp(rng: random.Random, contacts: int) -> Dict[str, Any]:
    """Contacts alternating between the box's +x and -x faces: a squeeze grasp."""
    return box_grasp(rng, contacts, faces=((0, 1.0), (0, -1.0)))


def mixed_candidates(seed: int, count: int) -> List[Dict[str, Any]]:
    """Candidates of 3 to 6 contacts on random faces: some hold the load, some do not."""
    rng = random.Random(seed)
    return [box_grasp(rng, rng.randint(3, 6)) for _ in range(count)]


def cross(a: Sequence[float], b: Sequence[float]) -> List[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def unbalanced_wrench(problem: Dict[str, Any], forces: Sequence[Sequence[float]]) -> List[float]:
    """`sum f_i + F` and `sum p_i x f_i + q x F + T`, computed here from the forces."""
    load = problem["load"]
    force = list(load["force"])
    point = list(load.get("point") or [0.0, 0.0, 0.0])
    torque = list(load.get("torque") or [0.0, 0.0, 0.0])
    total = force[:]
    moment = [m + t for m, t in zip(cross(point, force), torque)]
    for contact, f in zip(problem["contacts"], forces):
        total = [a + b for a, b in zip(total, f)]
        moment = [a + b for a, b in zip(moment, cross(contact["position"], f))]
    return total + moment


def example(name: str) -> Dict[str, Any]:
    """A problem of the repository's `examples/`."""
    problem: Dict[str, Any] = json.loads((REPO / "examples" / f"{name}.json").read_text())
    return problem


def free_port() -> int:
    """A loopback port nobody listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])
