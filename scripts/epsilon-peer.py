#!/usr/bin/env python3
"""The standard practice beside ours: the Ferrari-Canny epsilon of linearised cones
(inscribed pyramids of 4, 8 and 16 edges) by a convex hull, scipy.spatial.ConvexHull
(qhull), as GraspIt! and Dex-Net compute it, on the same candidates as our certified
brackets (written by `cargo bench --bench quality -- epsilon FILE`).

    python3 scripts/epsilon-peer.py FILE [--edges 4,8,16] [--markdown]

Conventions as docs/quality.md has them: the wrench of a contact force f at p is
(f, (p - c) x f / L), c the mean contact position, L the farthest contact's distance
from it; each pyramid edge at unit normal force. L1: the hull of the union of every
contact's edge wrenches; L-inf: the hull of their Minkowski sum (each contact's
{0} + edges), which has (edges + 1)^contacts points and is computed only where that is
at most 10,000. Prints, per contact count, edges and norm: the time per candidate of
the hull (points built and hull, the median), and the pyramid epsilon's error against
our bracket: (pyramid - lower) / lower, its mean and worst, and how often the pyramid's
epsilon lies inside our bracket (it cannot lie above it: the pyramid is inside the cone).
Needs numpy and scipy (scripts/epsilon-peer-requirements.txt).
"""

import argparse
import itertools
import json
import statistics
import sys
import time

import numpy as np
from scipy.spatial import ConvexHull

MAX_SUM_POINTS = 10_000


def frame(contacts):
    positions = np.array([c["position"] for c in contacts], dtype=float)
    centre = positions.mean(axis=0)
    length = max(np.linalg.norm(p - centre) for p in positions)
    return centre, length


def default_tangent(normal):
    # Any unit vector orthogonal to the normal: the pyramid's orientation about an
    # isotropic cone changes its epsilon a little, not its order.
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    tangent = helper - normal * normal.dot(helper)
    return tangent / np.linalg.norm(tangent)


def edge_wrenches(problem, edges):
    """Each contact's pyramid edges at unit normal force, as wrenches."""
    contacts = problem["contacts"]
    centre, length = frame(contacts)
    per_contact = []
    for contact in contacts:
        normal = np.array(contact["normal"], dtype=float)
        normal /= np.linalg.norm(normal)
        if contact.get("tangent") is not None:
            tangent = np.array(contact["tangent"], dtype=float)
            tangent -= normal * normal.dot(tangent)
            tangent /= np.linalg.norm(tangent)
        else:
            tangent = default_tangent(normal)
        bitangent = np.cross(normal, tangent)
        friction = contact["friction"]
        mu = (friction, friction) if isinstance(friction, (int, float)) else tuple(friction)
        arm = (np.array(contact["position"], dtype=float) - centre) / length
        wrenches = []
        for k in range(edges):
            phi = 2.0 * np.pi * k / edges
            force = normal + mu[0] * np.cos(phi) * tangent + mu[1] * np.sin(phi) * bitangent
            wrenches.append(np.concatenate([force, np.cross(arm, force)]))
        per_contact.append(np.array(wrenches))
    return per_contact


def hull_epsilon(points):
    """The radius of the largest ball about the origin in the points' hull (0 when the
    origin is not inside)."""
    try:
        hull = ConvexHull(points)
    except Exception:  # a flat set (qhull's QH6154 and the like): no ball fits
        return 0.0
    # equations: unit normal n and offset b with n . x + b <= 0 inside.
    return max(0.0, float(np.min(-hull.equations[:, -1])))


def pyramid_points(per_contact, norm):
    if norm == "epsilon_l1":
        return np.vstack(per_contact)
    if (len(per_contact[0]) + 1) ** len(per_contact) > MAX_SUM_POINTS:
        return None
    options = [np.vstack([np.zeros(6), wrenches]) for wrenches in per_contact]
    return np.array([np.sum(choice, axis=0) for choice in itertools.product(*options)])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("file")
    parser.add_argument("--edges", default="4,8,16")
    parser.add_argument("--markdown", action="store_true", help="the docs' table")
    args = parser.parse_args()
    candidates = json.load(open(args.file))
    edge_counts = [int(value) for value in args.edges.split(",")]
    print(
        "contacts | norm | edges | hull per candidate | pyramid vs our lower: mean | worst | "
        "pyramid inside our bracket | candidates"
    )
    by_contacts = sorted({candidate["contacts"] for candidate in candidates})
    for contacts in by_contacts:
        group = [c for c in candidates if c["contacts"] == contacts]
        for norm in ("epsilon_l1", "epsilon_linf"):
            for edges in edge_counts:
                times, errors, inside, done = [], [], 0, 0
                for candidate in group:
                    ours = candidate[norm]
                    if ours["status"] != "bracketed":
                        continue
                    started = time.perf_counter()
                    points = pyramid_points(edge_wrenches(candidate["problem"], edges), norm)
                    if points is None:
                        break
                    epsilon = hull_epsilon(points)
                    times.append(time.perf_counter() - started)
                    done += 1
                    lower, upper = ours["lower"], ours["upper"]
                    if epsilon > upper * (1 + 1e-9):
                        print(f"  pyramid above our upper: {epsilon} > {upper}", file=sys.stderr)
                    errors.append((epsilon - lower) / lower)
                    inside += lower <= epsilon <= upper
                if not times:
                    print(f"{contacts} | {norm} | {edges} | - (over {MAX_SUM_POINTS} points) | - | - | - | 0")
                    continue
                print(
                    f"{contacts} | {norm} | {edges} | {statistics.median(times) * 1e6:.0f} us | "
                    f"{statistics.mean(errors):+.2%} | {min(errors):+.2%} | {inside}/{done} | {done}"
                )


if __name__ == "__main__":
    main()
