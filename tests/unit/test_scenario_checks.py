"""The scenario loader's cross-field checks: radii, starts, joints, gains, hover, graphs."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from quadmanip.errors import QuadmanipInputError, TheoremConditionWarning
from quadmanip.scenario import load_scenario, validate_scenario

from .test_scenario_loader import MINIMAL, builtin_text, line_of, load_error, write


# --------------------------------------------------------------------------- cross-field
def test_safe_distance_not_below_detection_radius(tmp_path):
    for r in ("2.0", "3.0"):
        text = MINIMAL.replace("safe_distance = 1.0", f"safe_distance = {r}")
        msg = load_error(write(tmp_path, text))
        assert f"avoidance.safe_distance (line {line_of(text, 'safe_distance')})" in msg
        assert "smaller than" in msg


@pytest.mark.parametrize("r", ["0.0", "-1.0"])
def test_safe_distance_positive(tmp_path, r):
    text = MINIMAL.replace("safe_distance = 1.0", f"safe_distance = {r}")
    msg = load_error(write(tmp_path, text))
    assert f"avoidance.safe_distance (line {line_of(text, 'safe_distance')})" in msg
    assert "greater than 0" in msg


def test_agents_starting_within_r_name_both(tmp_path):
    text = MINIMAL.replace("position = [5.0, 0.0, 5.0]", "position = [0.5, 0.0, 5.0]")
    msg = load_error(write(tmp_path, text))
    assert "agents.1.position (line 8)" in msg
    assert "agents 0 and 1" in msg and "0.5 m apart" in msg


def test_agents_within_r_in_builtin_via_override():
    msg = load_error("example1", {"agents.3.position": [-14.0, 0.5, 5.0]})
    assert "agents 0 and 3" in msg and "(override)" in msg


@pytest.mark.parametrize("field", ["joints", "joint_target"])
def test_joint_vectors_must_match_arm(tmp_path, field):
    text = MINIMAL.replace(
        "position = [5.0, 0.0, 5.0]", f"position = [5.0, 0.0, 5.0]\n{field} = [0.0, 0.0, 0.0]"
    )
    msg = load_error(write(tmp_path, text))
    assert f"agents.1.{field} (line 9)" in msg and "has 3 angles" in msg and "2 joints" in msg


def test_three_joint_arm_needs_three_angles(tmp_path):
    base = MINIMAL + '[robot]\npreset = "three-joint"\n'
    bad = base.replace("position = [5.0, 0.0, 5.0]", "position = [5.0, 0.0, 5.0]\njoints = [0, 0]")
    msg = load_error(write(tmp_path, bad))
    assert "agents.1.joints" in msg and "3 joints" in msg
    good = base.replace(
        "position = [5.0, 0.0, 5.0]", "position = [5.0, 0.0, 5.0]\njoints = [0.0, 0.1, 0.2]"
    )
    scn = load_scenario(write(tmp_path, good))
    assert scn.agents[1].joints == [0.0, 0.1, 0.2]


def test_offset_wrong_length(tmp_path):
    text = MINIMAL.replace(
        "position = [5.0, 0.0, 5.0]", "position = [5.0, 0.0, 5.0]\noffset = [1.0, 0.0]"
    )
    msg = load_error(write(tmp_path, text))
    assert "agents.1.offset (line 9)" in msg and "expected 3 numbers, got 2" in msg


def test_three_joint_default_gains_are_filled(tmp_path):
    scn = load_scenario(write(tmp_path, MINIMAL + '[robot]\npreset = "three-joint"\n'))
    assert scn.gains.k_alpha1 == [5.0] * 3
    assert scn.gains.k_alpha2 == [2.0] * 3
    assert scn.gains.lambda_alpha == [10.0] * 3
    assert validate_scenario(scn, strict=False) == scn  # idempotent


def test_three_joint_gains_given_with_wrong_length(tmp_path):
    text = MINIMAL + '[robot]\npreset = "three-joint"\n[gains]\nlambda_alpha = [10.0, 10.0]\n'
    msg = load_error(write(tmp_path, text))
    assert f"gains.lambda_alpha (line {line_of(text, 'lambda_alpha')})" in msg
    assert "has 2 entries" in msg and "3 joints" in msg


def test_paper_gains_wrong_length(tmp_path):
    text = MINIMAL + "[gains]\nlambda_alpha = [10.0, 10.0, 10.0]\n"  # the paper's typo
    msg = load_error(write(tmp_path, text))
    assert f"gains.lambda_alpha (line {line_of(text, 'lambda_alpha')})" in msg
    assert "has 3 entries" in msg


def test_theorem_4_4_condition_warns(tmp_path):
    # MINIMAL's ring of two agents is one edge: λ_max(A) = 1, so K¹_α − K²_α > 0 is the test
    text = MINIMAL + "[gains]\nk_alpha1 = [5.0, 1.5]\nk_alpha2 = [2.0, 2.0]\n"
    with pytest.warns(TheoremConditionWarning, match="Theorem 4.4") as rec:
        scn = load_scenario(write(tmp_path, text))
    (warning,) = [w for w in rec if issubclass(w.category, TheoremConditionWarning)]
    assert "joint 1" in str(warning.message) and "errata 11" in str(warning.message)
    assert "joint 0" not in str(warning.message) and "λ_max(A) = 1" in str(warning.message)
    assert scn.gains.k_alpha1 == [5.0, 1.5]


def _k_nearest_text(n: int, k: int, k1: float, k2: float) -> str:
    rng = np.random.default_rng(0)
    starts = rng.uniform(0.0, 60.0, (n, 3)) + np.arange(n)[:, None] * [3.0, 0.0, 0.0]
    agents = "".join(
        f"[[agents]]\nposition = [{x:.3f}, {y:.3f}, {z + 5:.3f}]\n" for x, y, z in starts
    )
    return (
        f'name = "knn"\nduration = 1.0\n{agents}[graph]\ntopology = "k_nearest"\nk = {k}\n'
        f"[avoidance]\ndetection_radius = 2.0\nsafe_distance = 1.0\n"
        f"[gains]\nk_alpha1 = [{k1}, {k1}]\nk_alpha2 = [{k2}, {k2}]\n"
    )


def test_theorem_4_4_uses_the_actual_graph(tmp_path):
    from quadmanip.control.graph import make_graph

    # K¹ − 2K² = 1 > 0 passes the ring rule; a 3-nearest graph of 20 agents has λ_max ≈ 5
    text = _k_nearest_text(20, 3, 5.0, 2.0)
    with pytest.warns(TheoremConditionWarning) as rec:
        scn = load_scenario(write(tmp_path, text))
    pos = np.array([a.position for a in scn.agents])
    pattern = (make_graph("k_nearest", 20, 1.0, positions=pos, k=3).adjacency > 0).astype(float)
    lam = float(np.linalg.eigvalsh(pattern).max())
    assert 3.0 < lam < 8.0
    (warning,) = [w for w in rec if issubclass(w.category, TheoremConditionWarning)]
    msg = str(warning.message)
    assert "k_alpha1" in msg and "k_alpha2" in msg and f"λ_max(A) = {lam:.4g}" in msg
    assert "joint 0" in msg and "joint 1" in msg and "k_nearest (k = 3)" in msg
    assert f"k_alpha1[0] > {lam * 2.0:.4g}" in msg and f"k_alpha2[0] < {5.0 / lam:.4g}" in msg
    # the fix it names silences it
    with warnings.catch_warnings():
        warnings.simplefilter("error", TheoremConditionWarning)
        load_scenario(write(tmp_path, _k_nearest_text(20, 3, 2.0 * lam + 0.01, 2.0)))
        load_scenario(write(tmp_path, _k_nearest_text(20, 3, 5.0, 5.0 / lam - 0.01)))


def test_theorem_4_4_large_k_nearest_team_uses_sparse_spectrum(tmp_path):
    from quadmanip.scenario.theorem import arm_lambda_max

    text = _k_nearest_text(300, 4, 5.0, 2.0)  # above the dense limit: eigsh on CSR
    with pytest.warns(TheoremConditionWarning, match="λ_max"):
        scn = load_scenario(write(tmp_path, text))
    from quadmanip.control.graph import make_graph

    pos = np.array([a.position for a in scn.agents])
    dense = (make_graph("k_nearest", 300, 1.0, positions=pos, k=4).adjacency > 0).astype(float)
    assert arm_lambda_max(scn) == pytest.approx(float(np.linalg.eigvalsh(dense).max()), rel=1e-6)


def test_default_gains_do_not_warn(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", TheoremConditionWarning)
        load_scenario(write(tmp_path, MINIMAL))


def test_schema_enforces_positive_gains(tmp_path):
    text = MINIMAL + "[gains]\nk_phi = [10.0, 0.0, 10.0]\n"
    msg = load_error(write(tmp_path, text))
    assert f"gains.k_phi.1 (line {line_of(text, 'k_phi')})" in msg and "greater than 0" in msg


def test_rotors_too_weak_to_hover(tmp_path):
    text = MINIMAL + '[robot]\npreset = "physical"\nthrust_max = 3.0\n'
    msg = load_error(write(tmp_path, text))
    assert f"robot.thrust_max (line {line_of(text, 'thrust_max')})" in msg and "cannot hover" in msg


def test_rotor_minimum_above_hover(tmp_path):
    text = MINIMAL + '[robot]\npreset = "physical"\nthrust_min = 6.0\n'
    msg = load_error(write(tmp_path, text))
    assert f"robot.thrust_min (line {line_of(text, 'thrust_min')})" in msg and "hover thrust" in msg


def test_rotor_limits_inverted_is_model_error_with_robot_prefix(tmp_path):
    text = MINIMAL + "[robot]\nthrust_min = 5.0\nthrust_max = 4.0\n"
    msg = load_error(write(tmp_path, text))
    assert f"robot.thrust_min (line {line_of(text, 'thrust_min')})" in msg
    assert "thrust_min < thrust_max" in msg


def test_component_raises_hover_demand(tmp_path):
    # 1.6 kg without, 2.1 kg with the plate: 4.5 N rotors hold the first, not the second.
    base = MINIMAL + '[robot]\npreset = "physical"\nthrust_max = 4.5\n'
    load_scenario(write(tmp_path, base))
    msg = load_error(write(tmp_path, base + "component = true\n"))
    assert "robot.thrust_max" in msg and "2.1 kg" in msg


def test_strict_paper_inertia_is_an_error(tmp_path):
    path = write(tmp_path, MINIMAL)
    load_scenario(path)  # only a warning
    msg = load_error(path, strict=True)
    assert "robot.quadrotor.inertia" in msg and "triangle" in msg and "physical" in msg
    text = MINIMAL + "[robot]\nstrict = true\n"
    msg = load_error(write(tmp_path, text, "s.toml"))
    assert f"robot.quadrotor.inertia (line {line_of(text, '[robot]')})" in msg
    assert load_scenario(path, {"robot.preset": "physical"}, strict=True).robot.preset == "physical"


def test_graph_weight_negative(tmp_path):
    text = MINIMAL + "[graph]\nweight = -0.5\n"
    msg = load_error(write(tmp_path, text))
    assert f"graph.weight (line {line_of(text, 'weight')})" in msg and "at least 0" in msg


def test_graph_weight_zero_disconnects(tmp_path):
    text = MINIMAL + "[velocity_graph]\nweight = 0.0\n"
    msg = load_error(write(tmp_path, text))
    assert f"velocity_graph.weight (line {line_of(text, 'weight')})" in msg and "no edges" in msg


def test_custom_adjacency_not_connected(tmp_path):
    three = MINIMAL + "[[agents]]\nposition = [10.0, 0.0, 5.0]\n"
    text = three + '[graph]\ntopology = "custom"\nadjacency = [[0, 1, 0], [1, 0, 0], [0, 0, 0]]\n'
    msg = load_error(write(tmp_path, text))
    assert f"graph.adjacency (line {line_of(text, 'adjacency')})" in msg
    assert "not connected" in msg and "{0, 1} | {2}" in msg


def test_custom_adjacency_wrong_size_names_ghost_agents(tmp_path):
    text = (
        MINIMAL + '[graph]\ntopology = "custom"\nadjacency = [\n  [0, 1, 1],\n'
        "  [1, 0, 1],\n  [1, 1, 0],\n]\n"
    )
    msg = load_error(write(tmp_path, text))
    assert f"graph.adjacency (line {line_of(text, 'adjacency')})" in msg
    assert "3 x 3" in msg and "2 agents" in msg
    assert "don't exist" in msg


def test_custom_adjacency_negative_weight(tmp_path):
    text = MINIMAL + '[graph]\ntopology = "custom"\nadjacency = [[0, -1], [-1, 0]]\n'
    msg = load_error(write(tmp_path, text))
    assert f"graph.adjacency (line {line_of(text, 'adjacency')})" in msg
    assert "non-negative" in msg


def test_custom_adjacency_missing_and_unused(tmp_path):
    msg = load_error(write(tmp_path, MINIMAL + '[graph]\ntopology = "custom"\n'))
    assert "graph.adjacency" in msg and "required" in msg
    text = MINIMAL + "[graph]\nadjacency = [[0, 1], [1, 0]]\n"
    msg = load_error(write(tmp_path, text))
    assert f"graph.adjacency (line {line_of(text, 'adjacency')})" in msg
    assert "topology = 'custom'" in msg


def test_k_nearest_graph(tmp_path):
    four = (
        MINIMAL + "[[agents]]\nposition = [50.0, 0.0, 5.0]\n"
        "[[agents]]\nposition = [55.0, 0.0, 5.0]\n"
    )
    msg = load_error(write(tmp_path, four + '[graph]\ntopology = "k_nearest"\nk = 1\n'))
    assert "graph.k" in msg and "not connected" in msg
    msg = load_error(write(tmp_path, four + '[graph]\ntopology = "k_nearest"\n'))
    assert "graph.k" in msg and "required" in msg
    msg = load_error(write(tmp_path, four + '[graph]\ntopology = "k_nearest"\nk = 9\n'))
    assert "graph.k" in msg
    # the default gains (K¹_α − 2K²_α = 1) break Theorem 4.4 on this graph: λ_max(A) = 2.56
    with pytest.warns(TheoremConditionWarning, match=r"λ_max\(A\) = 2\.56"):
        scn = load_scenario(write(tmp_path, four + '[graph]\ntopology = "k_nearest"\nk = 2\n'))
    assert scn.graph.k == 2


def test_duration_shorter_than_sample_dt(tmp_path):
    text = MINIMAL.replace("duration = 10.0", "duration = 0.01")
    msg = load_error(write(tmp_path, text))
    assert "duration (line 2)" in msg and "sample_dt" in msg


def test_validate_scenario_directly():
    scn = load_scenario("example1")
    assert validate_scenario(scn, strict=False) is scn
    bad = scn.model_copy(
        update={"avoidance": scn.avoidance.model_copy(update={"safe_distance": 9.0})}
    )
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.safe_distance: "):
        validate_scenario(bad, strict=False)


def test_messages_follow_the_format(tmp_path):
    text = builtin_text("example2").replace("detection_radius = 1.5", "detection_radius = 0.2")
    path = write(tmp_path, text)
    msg = load_error(path)
    pattern = rf"^{re.escape(str(path))}: avoidance\.safe_distance \(line \d+\): [^;]+; .+$"
    assert re.match(pattern, msg), msg
