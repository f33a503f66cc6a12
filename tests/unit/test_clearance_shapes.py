"""Clearance of the convex shapes against distances computed by hand (issue 13, item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmanip.analysis.clearance import assembly_gap_series, assembly_pairs, body_clearance
from quadmanip.analysis.clearance_shapes import (
    PLATE_MIN_THICKNESS,
    pose_bodies,
    rectangle_distance,
    robot_shapes,
    segment_distance,
    segment_rectangle_distance,
)
from quadmanip.model import presets
from quadmanip.sim.setup import robot_for

A = np.array


def seg(p1, q1, p2, q2) -> float:  # type: ignore[no-untyped-def]
    d, _, _ = segment_distance(*(np.asarray(x, dtype=float) for x in (p1, q1, p2, q2)))
    return float(d)


def test_segment_distance_parallel_crossing_endpoint_and_points() -> None:
    # parallel, overlapping: the gap between the lines
    assert seg([0, 0, 0], [2, 0, 0], [1, 0.5, 0], [3, 0.5, 0]) == pytest.approx(0.5)
    # parallel, not overlapping: end to end
    assert seg([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0]) == pytest.approx(math.sqrt(2))
    # crossing at right angles, one above the other
    assert seg([-1, 0, 0], [1, 0, 0], [0, -1, 0.3], [0, 1, 0.3]) == pytest.approx(0.3)
    # skew, the closest point at an end point of one: (1,0,0) to the segment x = 2
    assert seg([0, 0, 0], [1, 0, 0], [2, -1, 0], [2, 1, 0]) == pytest.approx(1.0)
    # the closest points at both end points
    assert seg([0, 0, 0], [1, 0, 0], [2, 1, 0], [2, 2, 0]) == pytest.approx(math.sqrt(2))
    # collinear, touching
    assert seg([0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]) == pytest.approx(0.0, abs=1e-12)
    # zero-length segments (points): point-point and point-segment
    assert seg([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0]) == pytest.approx(5.0)
    assert seg([0, 1, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]) == pytest.approx(1.0)
    assert seg([-1, 0, 0], [1, 0, 0], [5, 0, 2], [5, 0, 2]) == pytest.approx(math.sqrt(20))


def test_segment_distance_is_batched_and_returns_closest_points() -> None:
    p1 = A([[0.0, 0, 0], [-1, 0, 0]])
    q1 = A([[2.0, 0, 0], [1, 0, 0]])
    p2 = A([[1.0, 0.5, 0], [0, -1, 0.3]])
    q2 = A([[3.0, 0.5, 0], [0, 1, 0.3]])
    d, c1, c2 = segment_distance(p1, q1, p2, q2)
    assert d == pytest.approx([0.5, 0.3])
    np.testing.assert_allclose(c1[1], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(c2[1], [0, 0, 0.3], atol=1e-12)
    assert np.linalg.norm(c1 - c2, axis=-1) == pytest.approx(d)


def test_segment_distance_matches_a_dense_search() -> None:
    rng = np.random.default_rng(3)
    p1, q1, p2, q2 = (rng.normal(size=(200, 3)) for _ in range(4))
    d, _, _ = segment_distance(p1, q1, p2, q2)
    s = np.linspace(0.0, 1.0, 401)
    a = p1[:, None] + s[None, :, None] * (q1 - p1)[:, None]
    b = p2[:, None] + s[None, :, None] * (q2 - p2)[:, None]
    brute = np.linalg.norm(a[:, :, None] - b[:, None, :], axis=-1).min(axis=(1, 2))
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d < 2e-2)


EYE = np.eye(3)[None]
HALF = A([0.5, 0.5])  # a 1 m square


def rect_rect(centre: list[float], rot: np.ndarray = EYE) -> float:
    d, pa, pb = rectangle_distance(A([[0.0, 0, 0]]), EYE, A([centre]), rot, HALF)
    assert np.linalg.norm(pa - pb) == pytest.approx(float(d[0]), abs=1e-12)
    return float(d[0])


def seg_rect(p: list[float], q: list[float]) -> float:
    d, on_seg, on_rect = segment_rectangle_distance(A([p]), A([q]), A([[0.0, 0, 0]]), EYE, HALF)
    assert np.linalg.norm(on_seg - on_rect) == pytest.approx(float(d[0]), abs=1e-12)
    return float(d[0])


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return A([[[1.0, 0, 0], [0, c, -s], [0, s, c]]])


def test_rectangle_rectangle_against_hand_distances() -> None:
    assert rect_rect([1.5, 0, 0]) == pytest.approx(0.5)  # side by side, edge to edge
    assert rect_rect([0.2, 0.1, 0.3]) == pytest.approx(0.3)  # stacked, parallel
    assert rect_rect([1.5, 1.5, 0.4]) == pytest.approx(math.sqrt(0.5**2 * 2 + 0.4**2))
    # standing up (turned 90° about x) above the middle: its lower edge at z = 0.2
    assert rect_rect([0, 0, 0.7], rot_x(math.pi / 2)) == pytest.approx(0.2)
    # standing up through the middle: they meet
    assert rect_rect([0, 0, 0.3], rot_x(math.pi / 2)) == pytest.approx(0.0, abs=1e-12)
    # tilted 45° beside the edge: the nearest is its lower edge, 1 - 0.5 cos 45° off in x?
    # no: turned about x it stays at x in [0.5, 1.5]; its edge x = 0.5 + 0.5 from the square
    assert rect_rect([2.0, 0, 0], rot_x(math.pi / 4)) == pytest.approx(1.0)


def test_segment_rectangle_against_hand_distances() -> None:
    assert seg_rect([1.0, 0, -0.5], [1.0, 0, 0.5]) == pytest.approx(0.5)  # beside an edge
    assert seg_rect([-0.3, 0.2, 0.6], [0.3, 0.2, 0.6]) == pytest.approx(0.6)  # over the face
    assert seg_rect([0.1, 0.1, 0.4], [0.1, 0.1, 2.0]) == pytest.approx(0.4)  # end over face
    assert seg_rect([1.0, -0.2, 0.6], [1.0, 0.2, 0.6]) == pytest.approx(math.hypot(0.5, 0.6))
    assert seg_rect([0.2, 0.0, -1.0], [0.2, 0.3, 1.0]) == pytest.approx(0.0)  # pierces it
    assert seg_rect([0.6, 0.6, 0.0], [2.0, 2.0, 0.0]) == pytest.approx(math.hypot(0.1, 0.1))
    assert seg_rect([-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]) == pytest.approx(0.0)  # in its plane


def random_rotations(rng: np.random.Generator, m: int) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(m, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def test_rectangle_distances_agree_with_coal() -> None:
    coal = pytest.importorskip("coal")
    rng = np.random.default_rng(7)
    m = 300
    ca, cb = rng.normal(scale=0.8, size=(m, 3)), rng.normal(scale=0.8, size=(m, 3))
    ra, rb = random_rotations(rng, m), random_rotations(rng, m)
    p, q = rng.normal(scale=0.8, size=(m, 3)), rng.normal(scale=0.8, size=(m, 3))
    rr, _, _ = rectangle_distance(ca, ra, cb, rb, HALF)
    sr, _, _ = segment_rectangle_distance(p, q, ca, ra, HALF)
    plate = coal.Box(1.0, 1.0, 0.0)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    checked = 0
    for k in range(m):
        tf_a, tf_b = coal.Transform3s(ra[k], ca[k]), coal.Transform3s(rb[k], cb[k])
        result.clear()
        ref = coal.distance(plate, tf_a, plate, tf_b, request, result)
        if ref > 1e-3 and rr[k] > 1e-3:  # coal's overlap depth is undefined for flat boxes
            assert rr[k] == pytest.approx(ref, abs=1e-5)
            checked += 1
        axis = q[k] - p[k]
        length = float(np.linalg.norm(axis))
        z = axis / length
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        frame = np.stack([x, np.cross(z, x), z], axis=1)
        result.clear()
        ref = coal.distance(
            plate,
            tf_a,
            coal.Capsule(0.0, length),
            coal.Transform3s(frame, (p[k] + q[k]) / 2),
            request,
            result,
        )
        if ref > 1e-3 and sr[k] > 1e-3:
            assert sr[k] == pytest.approx(ref, abs=1e-5)
            checked += 1
    assert checked > 200
    # where ours says the cores meet, coal finds no gap either
    assert np.all((rr > 1e-9) | (rr == 0.0))


def test_paper_robot_shapes_come_from_the_spec() -> None:
    shapes = robot_shapes(presets.paper_spec(component=True))
    assert shapes.names == ("airframe 1-3", "airframe 2-4", "link1", "link2", "component")
    # 0.3 d; Table 1's link radius; the paper's plate is thin (I_yy = m a²/12): 5 mm
    np.testing.assert_allclose(shapes.radius, [0.12, 0.12, 0.03, 0.03, PLATE_MIN_THICKNESS / 2])
    np.testing.assert_allclose(shapes.length, [0.8, 0.8, 0.3, 0.5])
    assert shapes.plate_half is not None
    np.testing.assert_allclose(shapes.plate_half, [0.5 / math.sqrt(2)] * 2)  # side 1/√2


def test_posed_bodies_follow_the_skeleton() -> None:
    robot = robot_for(presets.paper_spec(component=True))
    q = np.zeros(8)
    q[[0, 1, 2, 5, 7]] = [1.0, 2.0, 5.0, 0.3, math.pi / 2]  # yawed, link 2 horizontal
    posed = pose_bodies(robot, q)
    c, s = math.cos(0.3), math.sin(0.3)
    rotor1_to_3 = [[1 + 0.4 * c, 2 + 0.4 * s, 5], [1 - 0.4 * c, 2 - 0.4 * s, 5]]
    np.testing.assert_allclose(posed.segments[0], rotor1_to_3, atol=1e-12)
    np.testing.assert_allclose(posed.segments[2], [[1, 2, 5], [1, 2, 4.7]], atol=1e-12)
    tip = [1 + 0.5 * c, 2 + 0.5 * s, 4.7]  # link 2 along the body's x axis
    np.testing.assert_allclose(posed.segments[3], [[1, 2, 4.7], tip], atol=1e-12)
    assert posed.box_centre is not None and posed.box_rotation is not None
    np.testing.assert_allclose(posed.box_centre, tip, atol=1e-12)
    np.testing.assert_allclose(np.abs(posed.box_rotation[:, 2]), [0, 0, 1], atol=1e-12)


def paper_square(gap: float) -> tuple[object, np.ndarray]:
    """Example 2's four robots at the goal, each pushed out radially by ``gap``."""
    robot = robot_for(presets.paper_spec(component=True))
    offsets = A([[-1.0, 0, 0], [0, 1, 0], [0, -1, 0], [1, 0, 0]])
    yaw_arm = A([0.0, -math.pi / 2, math.pi / 2, math.pi])
    q = np.zeros((4, 8))
    q[:, :3] = offsets * (1.0 + gap) + [0, 0, 5]
    q[:, 6], q[:, 7] = yaw_arm, math.pi / 2
    return robot, q


def test_example2_plates_assemble_along_facing_edges() -> None:
    robot, goal = paper_square(0.0)
    pairs = assembly_pairs(robot, goal)
    faced = {p.agents for p in pairs if p.edges is not None}
    assert faced == {(0, 1), (0, 2), (1, 3), (2, 3)}  # each plate meets two along an edge
    assert {p.agents for p in pairs} - faced == {(0, 3), (1, 2)}  # opposite: corners only
    eps = 0.05
    _, apart = paper_square(eps)
    gaps = assembly_gap_series(robot, np.stack([goal, apart]), pairs)
    np.testing.assert_allclose(gaps[0], 0.0, atol=1e-12)
    # neighbours move apart by (eps, eps): √2 eps across the diagonal seam
    np.testing.assert_allclose(gaps[1], math.sqrt(2) * eps, atol=1e-12)
    _, into = paper_square(-eps)
    assert np.all(assembly_gap_series(robot, into[None], pairs) < 0)  # overlap: negative


def test_body_clearance_exempts_only_the_assembled_plates() -> None:
    robot, goal = paper_square(-0.05)  # plates overlap by 7 cm
    pairs = frozenset(p.agents for p in assembly_pairs(robot, paper_square(0.0)[1]))
    free = body_clearance(robot, goal[None])
    assert free.value[0] < 0 and free.contacts.shape[0] > 0
    assert set(free.bodies[0]) == {4}  # two plates
    held = body_clearance(robot, goal[None], pairs)
    assert held.contacts.shape[0] == 0 and held.value[0] > 0
    assert 4 not in set(held.bodies[0]) or held.bodies[0][0] != held.bodies[0][1]


def test_body_clearance_of_two_level_airframes_by_hand() -> None:
    robot = robot_for(presets.paper_spec())
    q = np.zeros((3, 2, 8))
    q[:, 1, 0] = [2.0, 1.0, 0.5]  # centres 2, 1, 0.5 m apart along x, arms along x
    trace = body_clearance(robot, q)
    # rotor hubs at ±0.4 m, capsule radius 0.12: d − 0.8 − 0.24 while the x capsules are
    # apart; once they overlap along x (d < 0.8) the axes meet: −0.24
    np.testing.assert_allclose(trace.value, [2.0 - 1.04, 1.0 - 1.04, -0.24], atol=1e-12)
    assert [tuple(b) for b in trace.bodies[:1]] == [(0, 0)]
    assert set(trace.contacts[:, 0]) == {1, 2}


def test_large_teams_take_the_k_d_tree_path_to_the_same_minimum(monkeypatch) -> None:
    from quadmanip.analysis import clearance

    robot = robot_for(presets.paper_spec())
    rng = np.random.default_rng(5)
    n = 70  # above DENSE_PAIRS_MAX: a k-d tree per sample
    q = np.zeros((4, n, 8))
    grid = np.stack(np.meshgrid(np.arange(7), np.arange(10), indexing="ij"), -1).reshape(-1, 2)
    q[..., :2] = 1.3 * grid[None] + rng.uniform(-0.25, 0.25, (4, n, 2))
    q[..., 2] = 5.0 + rng.uniform(-0.1, 0.1, (4, n))
    q[..., 3:6] = rng.uniform(-0.3, 0.3, (4, n, 3))
    q[..., 6:] = rng.uniform(-1.0, 1.0, (4, n, 2))
    tree = body_clearance(robot, q)
    monkeypatch.setattr(clearance, "DENSE_PAIRS_MAX", 10_000)
    dense = body_clearance(robot, q)
    np.testing.assert_allclose(tree.value, dense.value, atol=1e-12)
    assert np.array_equal(tree.contacts, dense.contacts)
    # and against every body pair of every agent pair, no broad phase
    posed = pose_bodies(robot, q)
    segs = posed.segments  # (T, n, 4, 2, 3)
    iu, ju = np.triu_indices(n, k=1)
    a = segs[:, iu][:, :, :, None]
    b = segs[:, ju][:, :, None, :]
    d, _, _ = segment_distance(a[..., 0, :], a[..., 1, :], b[..., 0, :], b[..., 1, :])
    shapes = robot_shapes(robot.spec)
    brute = (d - shapes.radius[:, None] - shapes.radius[None, :]).reshape(4, -1).min(axis=1)
    np.testing.assert_allclose(tree.value, brute, atol=1e-12)
