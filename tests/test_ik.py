"""Inverse kinematics (cgrender.animation.ik): analytic 2-link arm, random reachable targets
with limits, unreachable targets, continuity and determinism, for every solver."""
import math

import numpy as np
import pytest

from cgrender.animation import ik
from cgrender.animation import quaternion as Q
from cgrender.animation.skeleton import Skeleton

METHODS = list(ik.METHODS)
L1, L2 = 1.0, 0.7


def _planar_arm(elbow=(-170, 170)):
    """Shoulder at the origin, upper arm L1 and forearm L2 along +x; both joints are hinges
    about z (the first axis of 'zyx'), the elbow within ``elbow`` degrees."""
    lim = [[[-180, 180], [0, 0], [0, 0]], [list(elbow), [0, 0], [0, 0]], None]
    return Skeleton(["shoulder", "elbow", "wrist"], [-1, 0, 1], [[0, 0, 0], [L1, 0, 0], [L2, 0, 0]],
                    ["zyx", "zyx", "zyx"], lim)


def _z_angle(q):
    axis, angle = Q.to_axis_angle(q)
    return math.copysign(angle, axis[2])


def _check_law_of_cosines(method, sk, one_sided):
    pose = sk.rest_pose()
    pose[1] = Q.from_axis_angle([0, 0, 1.0], 0.5)       # start bent: the positive branch
    rng = np.random.default_rng(4)
    for _ in range(8):
        d = rng.uniform(abs(L1 - L2) + 0.05, L1 + L2 - 0.05)
        phi = rng.uniform(-math.pi, math.pi)
        target = d * np.array([math.cos(phi), math.sin(phi), 0.0])
        res = ik.solve(sk, pose, "wrist", 2, target, method=method)
        assert res.reached and res.error < 1e-5
        # law of cosines: d^2 = L1^2 + L2^2 + 2 L1 L2 cos(elbow); two mirror solutions
        elbow = math.acos((d * d - L1 * L1 - L2 * L2) / (2 * L1 * L2))
        got_s, got_e = _z_angle(res.pose[0]), _z_angle(res.pose[1])
        if one_sided:
            assert got_e > 0
        elbow = math.copysign(elbow, got_e)
        shoulder = phi - math.atan2(L2 * math.sin(elbow), L1 + L2 * math.cos(elbow))
        assert got_e == pytest.approx(elbow, abs=2e-5)
        assert math.remainder(got_s - shoulder, 2 * math.pi) == pytest.approx(0.0, abs=2e-5)
        # the hinges stay hinges (no x / y rotation), within their ranges
        assert sk.within_limits(res.pose, 1e-6)
        np.testing.assert_allclose(res.pose[:2, 1:3], 0.0, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_two_link_arm_matches_law_of_cosines(method):
    _check_law_of_cosines(method, _planar_arm(), one_sided=False)


@pytest.mark.parametrize("method", METHODS)
def test_two_link_arm_one_sided_elbow(method):
    """An elbow that bends one way only (0..170 degrees): the solution is unique.  CCD and
    FABRIK alone can stall with the arm straight at the elbow's 0 limit (a saddle of the
    error that their per-joint / positional steps do not leave); DLS reaches every target,
    and so do CCD and FABRIK with their DLS fallback (the default)."""
    _check_law_of_cosines(method, _planar_arm((0, 170)), one_sided=True)


def _limited_chain():
    """A 5-joint chain (4 rotating joints + tip), each with an Euler box in 'zxy'."""
    box = [[-80, 80], [-60, 60], [-45, 45]]
    names = ["j0", "j1", "j2", "j3", "tip"]
    offs = [[0, 0, 0], [0, 1.0, 0], [0, 0.8, 0.1], [0.1, 0.6, 0], [0, 0.5, 0]]
    return Skeleton(names, [-1, 0, 1, 2, 3], offs, ["zxy"] * 5, [box] * 4 + [None]), np.array(box)


@pytest.mark.parametrize("method", METHODS)
def test_random_reachable_targets_with_limits(method):
    sk, box = _limited_chain()
    rng = np.random.default_rng(21)
    misses = []
    for k in range(12):
        # a target made by FK of a random pose inside the limits is reachable
        ang = rng.uniform(box[:, 0], box[:, 1], size=(5, 3)) * 0.9
        tgt_pose = Q.from_euler(ang, "zxy", degrees=True)
        target = sk.joint_positions(tgt_pose)[4]
        res = ik.solve(sk, sk.rest_pose(), "tip", 4, target, method=method, tolerance=1e-6)
        assert np.all(np.isfinite(res.pose))
        assert sk.within_limits(res.pose, 1e-6)
        got = sk.joint_positions(res.pose)[4]
        assert np.linalg.norm(got - target) == pytest.approx(res.error, abs=1e-12)
        if res.error > 1e-4:
            misses.append(k)
    # every solver reaches every one (FABRIK, which clamps after each positional pass,
    # through its DLS fallback)
    assert misses == [], misses


@pytest.mark.parametrize("method", METHODS)
def test_random_reachable_targets_unlimited_seven_joints(method):
    n = 7
    sk = Skeleton([f"j{i}" for i in range(n + 1)], [-1] + list(range(n)), [[0, 0, 0]] + [[0, 1.0, 0]] * n)
    rng = np.random.default_rng(8)
    for _ in range(10):
        target = sk.joint_positions(Q.from_rotation_vector(rng.normal(size=(n + 1, 3)) * 0.6))[n]
        res = ik.solve(sk, sk.rest_pose(), f"j{n}", n, target, method=method)
        assert res.reached and res.error < 1e-4


@pytest.mark.parametrize("method", METHODS)
def test_unreachable_target_stretches_chain_toward_it(method):
    sk = _planar_arm()
    sk = Skeleton(sk.names, sk.parents, sk.offsets)                    # no limits
    pose = sk.rest_pose()
    pose[0] = Q.from_axis_angle([0.2, 1, 0.3], 0.8)
    pose[1] = Q.from_axis_angle([0, 0, 1.0], 1.2)
    target = np.array([1.0, 2.0, -2.5])
    res = ik.solve(sk, pose, "wrist", 2, target, method=method)
    assert not res.reached
    assert np.all(np.isfinite(res.pose))
    p = sk.joint_positions(res.pose)
    u = target / np.linalg.norm(target)
    for a, b in ((0, 1), (1, 2)):
        bone = (p[b] - p[a]) / np.linalg.norm(p[b] - p[a])
        np.testing.assert_allclose(bone, u, atol=1e-9)
    assert res.error == pytest.approx(np.linalg.norm(target) - (L1 + L2), abs=1e-9)
    # solving again from the stretched pose changes nothing (no oscillation)
    again = ik.solve(sk, res.pose, "wrist", 2, target, method=method)
    assert Q.angle_between(again.pose, res.pose).max() < 1e-9


@pytest.mark.parametrize("method", METHODS)
def test_unreachable_with_limits_stays_in_limits(method):
    sk, _ = _limited_chain()
    res = ik.solve(sk, sk.rest_pose(), "tip", 4, [10.0, -3.0, 4.0], method=method)
    assert not res.reached and np.isfinite(res.error) and res.error > 5.0
    assert sk.within_limits(res.pose, 1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_continuity_and_determinism_for_a_moving_target(method):
    """The frame-k solve starts from frame k-1: a slowly moving target gives a slowly
    moving pose, and the same inputs give bit-identical outputs."""
    n = 5
    sk = Skeleton([f"j{i}" for i in range(n + 1)], [-1] + list(range(n)), [[0, 0, 0]] + [[0, 0.6, 0]] * n)
    frames = 60
    t = np.linspace(0.0, 2 * math.pi, frames)
    targets = np.stack([1.2 * np.cos(t), 1.5 + 0.3 * np.sin(2 * t), 1.2 * np.sin(t)], axis=1)
    start = sk.rest_pose()
    start[1:n] = Q.from_axis_angle([1.0, 0, 0], 0.3)
    poses, reached, errors = ik.solve_sequence(sk, start, f"j{n}", n, targets, method=method)
    assert reached.all() and errors.max() < 1e-4
    step_target = np.linalg.norm(np.diff(targets, axis=0), axis=1).max()          # ~0.13
    joint_steps = Q.angle_between(poses[1:], poses[:-1])                          # (F-1, J)
    # each joint turns by a few degrees per frame, never a jump to another solution
    assert joint_steps.max() < math.radians(15), math.degrees(joint_steps.max())
    pos = np.stack([sk.joint_positions(p) for p in poses])
    assert np.linalg.norm(np.diff(pos, axis=0), axis=2).max() < 3 * step_target
    again = ik.solve_sequence(sk, start, f"j{n}", n, targets, method=method)[0]
    np.testing.assert_array_equal(again, poses)


def test_only_chain_joints_change_and_root_translation():
    sk = Skeleton(["root", "a", "b", "c", "side"], [-1, 0, 1, 2, 0],
                  [[0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0]])
    pose = Q.normalize(np.random.default_rng(1).normal(size=(5, 4)))
    rt = np.array([0.5, 0.0, -0.5])
    target = sk.joint_positions(pose, rt)[1] + [0.8, 1.0, 0.3]
    for method in METHODS:
        res = ik.solve(sk, pose, "c", 2, target, method=method, root_translation=rt)
        assert res.reached
        np.testing.assert_array_equal(res.pose[[0, 3, 4]], pose[[0, 3, 4]])
        np.testing.assert_allclose(sk.joint_positions(res.pose, rt)[3], target, atol=1e-5)


def test_bad_arguments():
    sk = _planar_arm()
    with pytest.raises(ValueError, match="method"):
        ik.solve(sk, sk.rest_pose(), "wrist", 2, [1, 0, 0], method="jacobian")
    with pytest.raises(ValueError, match="target"):
        ik.solve(sk, sk.rest_pose(), "wrist", 2, [1, np.nan, 0])
    with pytest.raises(ValueError, match="ancestors"):
        ik.solve(sk, sk.rest_pose(), "wrist", 3, [1, 0, 0])


@pytest.mark.parametrize("method", METHODS)
def test_fk_ik_round_trip_on_a_mocap_arm(method):
    """FK of a real walk frame gives the wrist's position; from a disturbed arm, IK on the
    collar-shoulder-elbow chain brings the wrist back there; the rest of the body and the
    wrist's own rotation are untouched."""
    from pathlib import Path

    from cgrender.animation import mocap

    m = mocap.load(Path(__file__).resolve().parent.parent / "assets" / "walk.bvh")
    sk = Skeleton.from_motion(m)
    pose, rt = m.local_rotations(20), m.root_translation(20)
    wrist = sk.index("LeftWrist")
    goal = sk.joint_positions(pose, rt)[wrist]
    start = pose.copy()
    for j in sk.chain(wrist, 3):
        start[j] = Q.multiply(start[j], Q.from_axis_angle([1.0, 0.5, 0.0], 0.4))
    res = ik.solve(sk, start, wrist, 3, goal, method=method, root_translation=rt)
    assert res.reached and res.error < 1e-4
    np.testing.assert_allclose(sk.joint_positions(res.pose, rt)[wrist], goal, atol=1e-4)
    others = [j for j in range(len(sk)) if j not in sk.chain(wrist, 3)]
    np.testing.assert_array_equal(res.pose[others], start[others])


def test_full_translations_argument():
    """``translations=`` (offsets plus position channels on any joint, as a Motion gives
    them) is used for the chain's base and bones."""
    sk = Skeleton(["root", "a", "b", "c"], [-1, 0, 1, 2], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]])
    pose = sk.rest_pose()
    pose[1] = Q.from_axis_angle([0, 0, 1.0], 0.3)
    tr = sk.offsets.copy()
    tr[0] += [2.0, 0.0, 1.0]            # root position channels
    tr[2] += [0.0, 0.5, 0.0]            # a stretchy joint: position channels on "b"
    target = np.array([2.5, 2.0, 1.3])
    for method in METHODS:
        res = ik.solve(sk, pose, "c", 2, target, method=method, translations=tr)
        assert res.reached
        np.testing.assert_allclose(sk.fk(res.pose, translations=tr)[3, :3, 3], target, atol=1e-5)


def test_plain_fabrik_stalls_where_the_fallback_reaches():
    """The fallback is what makes limited FABRIK reach: without it some of these reachable
    targets are missed (and reported so), with it none is."""
    sk, box = _limited_chain()
    rng = np.random.default_rng(21)
    plain, full = 0, 0
    for _ in range(12):
        ang = rng.uniform(box[:, 0], box[:, 1], size=(5, 3)) * 0.9
        target = sk.joint_positions(Q.from_euler(ang, "zxy", degrees=True))[4]
        a = ik.solve(sk, sk.rest_pose(), "tip", 4, target, method="fabrik", fallback=False)
        b = ik.solve(sk, sk.rest_pose(), "tip", 4, target, method="fabrik")
        assert a.reached == (a.error <= 1e-6 * 3.0)
        plain += a.reached
        full += b.reached
    assert full == 12 and plain < 12


# ----------------------------------------------------------------- swing-twist limits


def _st_quat(swing_axis, swing_deg, twist_deg, axis=(0.0, 1.0, 0.0)):
    return Q.multiply(Q.from_axis_angle(swing_axis, math.radians(swing_deg)),
                      Q.from_axis_angle(axis, math.radians(twist_deg)))


def test_swing_twist_decomposition_and_clamp_by_hand():
    # swing 50 deg about x, twist 70 deg about y: recovered exactly
    q = _st_quat([1.0, 0, 0], 50, 70)
    sw, tw = Q.swing_twist(q, [0, 1.0, 0])
    np.testing.assert_allclose(sw, Q.from_axis_angle([1.0, 0, 0], math.radians(50)), atol=1e-12)
    np.testing.assert_allclose(tw, Q.from_axis_angle([0, 1.0, 0], math.radians(70)), atol=1e-12)
    # cone 30, twist [-20, 40]: swing shortened to 30 about x, twist clipped to 40
    c = Q.clamp_swing_twist(q, [0, 1.0, 0], math.radians(30), np.radians([-20, 40]))
    np.testing.assert_allclose(Q.canonical(c), Q.canonical(_st_quat([1.0, 0, 0], 30, 40)), atol=1e-12)
    # inside: unchanged bit for bit; the kernel twin agrees everywhere
    inside = _st_quat([0, 0, 1.0], 10, -5)
    np.testing.assert_array_equal(Q.clamp_swing_twist(inside, [0, 1.0, 0], 0.5, (-0.5, 0.5)), inside)
    rng = np.random.default_rng(3)
    st = np.array([1.0, math.radians(35), math.radians(-25), math.radians(15), 0.0, 0.6, 0.8])
    for q in Q.normalize(rng.normal(size=(50, 4))):
        a = Q.canonical(Q.clamp_swing_twist(q, st[4:], st[1], st[2:4]))
        b = Q.canonical(ik.swing_twist_clamp(q, st))
        np.testing.assert_allclose(a, b, atol=1e-12)
        # the result is inside: swing angle <= cone, twist within range
        sw, tw = Q.swing_twist(a, st[4:])
        assert 2 * math.acos(min(1.0, sw[0])) <= st[1] + 1e-9
        tau = 2 * math.atan2(tw[1:] @ st[4:], tw[0])
        assert st[2] - 1e-9 <= tau <= st[3] + 1e-9


def _st_chain():
    """4 rotating joints along +y (bones 1, 0.8, 0.6, 0.5), each with a 50-degree swing cone
    and twist in [-30, 30] about its bone (the default twist axis: the child offset)."""
    names = ["j0", "j1", "j2", "j3", "tip"]
    offs = [[0, 0, 0], [0, 1.0, 0], [0, 0.8, 0], [0, 0.6, 0], [0, 0.5, 0]]
    st = [(50.0, (-30.0, 30.0), None)] * 4 + [None]
    return Skeleton(names, [-1, 0, 1, 2, 3], offs, swing_twist=st)


@pytest.mark.parametrize("method", METHODS)
def test_swing_twist_limited_chain_reaches_reachable_targets(method):
    sk = _st_chain()
    np.testing.assert_allclose(sk.swing_twist[1][2], [0, 1, 0])
    rng = np.random.default_rng(5)
    for k in range(10):
        # FK of a random pose inside the limits (swing < 45, twist < 27) is reachable
        pose = sk.rest_pose()
        for j in range(4):
            ax = rng.normal(size=3)
            ax[1] = 0.0
            pose[j] = _st_quat(ax / np.linalg.norm(ax), rng.uniform(0, 45), rng.uniform(-27, 27))
        assert sk.within_limits(pose)
        target = sk.joint_positions(pose)[4]
        res = ik.solve(sk, sk.rest_pose(), "tip", 4, target, method=method)
        assert res.reached, (k, res.error)
        assert sk.within_limits(res.pose, 1e-6), k
        np.testing.assert_allclose(sk.joint_positions(res.pose)[4], target, atol=1e-5)


@pytest.mark.parametrize("method", METHODS)
def test_swing_cone_bounds_an_unreachable_bend(method):
    """A single joint with a 30-degree cone cannot point at a target 90 degrees away: it
    stops on the cone's rim, tilted 30 degrees towards the target, and reports a miss."""
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1.0, 0]], swing_twist=[(30.0, None, None), None])
    res = ik.solve(sk, sk.rest_pose(), "b", 1, [1.0, 0, 0], method=method)
    assert not res.reached
    tip = sk.joint_positions(res.pose)[1]
    np.testing.assert_allclose(tip, [math.sin(math.radians(30)), math.cos(math.radians(30)), 0], atol=1e-6)
    assert sk.within_limits(res.pose, 1e-6)


def test_scene_swing_twist_keys(tmp_path):
    """``swing`` / ``twist`` / ``twist_axis`` on scene joints reach the solver: a shoulder
    with a 30-degree cone ends on the rim towards a target 90 degrees away."""
    from cgrender.animation import rig
    from cgrender.errors import SceneError
    from cgrender.scene.loader import load_scene

    text = """\
camera: {{position: [0, 1, 6], look_at: [0, 1, 0]}}
objects:
  - skeleton:
      joints:
        - {{name: base}}
        - {{name: shoulder, parent: base, {keys}}}
        - {{name: hand, parent: shoulder, offset: [0, 1, 0]}}
      ik: {{end: hand, chain: 1, target: [1, 0, 0], solver: {solver}}}
"""
    p = tmp_path / "st.yaml"
    for solver in METHODS:
        p.write_text(text.format(keys="swing: 30, twist: [-10, 10]", solver=solver))
        posed = rig.pose(load_scene(p).objects[0])
        assert posed.skeleton.swing_twist[1] is not None
        np.testing.assert_allclose(posed.world[2, :3, 3], [0.5, math.cos(math.radians(30)), 0], atol=1e-6)
        assert posed.ik[0][1] is False
    for keys, msg in (("swing: 200", "swing"), ("twist: [20, -20]", "below the lower"),
                      ("twist_axis: [0, 1, 0]", "needs 'swing' or 'twist'"),
                      ("swing: 10, twist_axis: [0, 0, 0]", "nonzero")):
        p.write_text(text.format(keys=keys, solver="dls"))
        with pytest.raises(SceneError, match=msg):
            load_scene(p)


def test_skeleton_clamp_matches_the_kernel():
    """Skeleton.clamp_to_limits (numpy) and the IK kernels' clamp agree on a joint with an
    Euler box and a swing-twist limit, and the result satisfies within_limits."""
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1.0, 0]], ["zxy", "zxy"],
                  [[[-40, 40], [-20, 20], [-60, 60]], None], swing_twist=[(25.0, (-15.0, 30.0), None), None])
    chain_st = sk.swing_twist_array()[0]
    lim = np.radians(sk.limits[0])
    rng = np.random.default_rng(9)
    for q in Q.normalize(rng.normal(size=(40, 4))):
        pose = sk.rest_pose()
        pose[0] = q
        a = sk.clamp_to_limits(pose)[0]
        b = ik._clamp(q, np.array([2, 0, 1]), lim, True, chain_st)
        np.testing.assert_allclose(Q.canonical(a), Q.canonical(b), atol=1e-10)
        # swing-twist holds exactly; the Euler box may be left again by the swing clamp
        cone, (lo, hi), axis = sk.swing_twist[0]
        sw, tw = Q.swing_twist(a, axis)
        assert 2 * math.acos(min(1.0, sw[0])) <= cone + 1e-9
