"""The paper's IK and the exact linkage's, their exact FK inverses, the servo mapping, and refusal of
unreachable targets."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gridwalk.errors import UserError
from gridwalk.robot import (
    UnreachableError,
    fk_offsets,
    forward_kinematics,
    ik_offsets,
    inverse_kinematics,
    joint_to_servo_deg,
    load_profile,
    neutral_feet,
    offsets_to_servos,
    servo_deg_to_counts,
    servo_deg_to_joint,
    solve,
)
from gridwalk.robot.kinematics import ABOVE_HIP, FOLDED, LIMIT, TOO_FAR, _ik, fk_exact, ik_exact, theta0

P = load_profile()  # ik = "exact"
PAPER = P.with_gait_set("paper")  # ik = "paper"


def _paper_leg(dx, dy, dz, front, left):
    """The paper's equations for one leg, written out with the math module (degrees out)."""
    d, t0, h0 = 50.0, 20.0, math.sqrt((2 * 50 * math.cos(math.radians(30)) + 12) ** 2 - 20 ** 2)
    L0 = 2 * d * math.cos(math.radians(30))
    g0 = math.asin(t0 / (L0 + 12))
    if left:
        gamma = math.atan((t0 + dy) / (h0 - dz)) - g0
        L = math.sqrt((L0 - dz / math.cos(g0 + gamma)) ** 2 + dx ** 2)
    else:
        gamma = g0 - math.atan((t0 - dy) / (h0 - dz))
        L = math.sqrt((L0 - dz / math.cos(g0 - gamma)) ** 2 + dx ** 2)
    beta = 2 * math.acos(L / (2 * d))
    alpha = beta / 2 - math.asin(dx / L) if front else beta / 2 + math.asin(dx / L)
    return [math.degrees(alpha), math.degrees(beta), math.degrees(gamma)]


def test_ik_is_the_papers_equations():
    off = np.array([[12.0, -7.0, 20.0, -15.0], [5.0, -9.0, 11.0, 3.0], [-8.0, 25.0, 4.0, -12.0]])
    assert PAPER.ik == "paper"
    got = np.degrees(ik_offsets(PAPER, off))
    for leg, (front, left) in enumerate([(1, 1), (0, 1), (1, 0), (0, 0)]):
        want = _paper_leg(*off[:, leg], front, left)
        assert got[:, leg] == pytest.approx(want, abs=1e-9)


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _linkage_foot(alpha, beta, gamma, leg):
    """The physical leg built link by link with rotation matrices (independent of gridwalk's formulas): the roll
    axis along x through the hip, the pitch axis 12 mm further along the rolled leg, thigh and shank of 50 mm;
    returns the foot's offset from its neutral position (mm)."""
    front, left = leg in (0, 2), leg in (0, 1)
    d, h = 50.0, 12.0
    g0 = P.geometry.gamma0_rad
    psi = g0 + gamma if left else g0 - gamma
    roll = _rot_x(psi if left else -psi)  # left feet swing to +y, right feet to -y
    down = np.array([0.0, 0.0, -1.0])
    # In the leg plane: thigh pitched by alpha from straight down, the knee bends back by beta.
    sgn = -1.0 if front else 1.0  # a larger alpha swings a front foot back and a rear foot forward
    thigh = _rot_y(-sgn * alpha) @ down * d
    shank = _rot_y(-sgn * (alpha - beta)) @ down * d
    foot = roll @ (down * h + thigh + shank)
    neutral = np.array([0.0, (1 if left else -1) * P.geometry.toe_out_mm, -P.geometry.height0_mm])
    return foot - neutral


def test_fk_exact_is_the_physical_linkage():
    rng = np.random.default_rng(7)
    angles = theta0(P) + np.radians(rng.uniform(-20, 20, size=(200, 3, 4)))
    got = fk_exact(P, angles)
    for a, off in zip(angles, got):
        for leg in range(4):
            assert off[:, leg] == pytest.approx(_linkage_foot(*a[:, leg], leg), abs=1e-9)


def test_exact_ik_inverts_the_linkage_and_the_paper_ik_misplaces_sideways_feet():
    off = np.array([[10.0, -12.0, 5.0, 0.0], [20.0, 0.0, -16.9, 14.0], [0.0, 8.0, 0.0, 30.0]])
    assert np.abs(fk_exact(P, ik_exact(P, off)) - off).max() < 1e-9
    # The same target through the paper's IK: a 20 mm sideways foot ends up mm above where it was meant to be.
    paper_feet = fk_exact(P, ik_offsets(PAPER, off))
    assert abs(paper_feet[2, 1]) > 3.0  # leg 1 at dy = 20 mm
    # Neutral is neutral for both.
    assert np.allclose(ik_exact(P, np.zeros((3, 4))), theta0(P), atol=1e-12)


def test_paper_turn_needs_more_than_the_legs_reach():
    """The authors' turn, counted with the hip-roll offset: left-front 101.4 mm, right-rear 107.9 mm of 100."""
    from gridwalk.robot import gait

    with np.errstate(all="ignore"):
        L = _ik(P.geometry, gait(PAPER, "turn_left").feet, exact=True)[3]
    assert L.max(axis=0)[[0, 3]] == pytest.approx([101.4, 107.9], abs=0.05)


def test_neutral_pose_gives_neutral_degrees_and_counts():
    angles = ik_offsets(P, np.zeros((3, 4)))
    assert np.allclose(np.degrees(angles), [[30] * 4, [60] * 4, [0] * 4], atol=1e-12)
    deg, counts = offsets_to_servos(P, np.zeros((3, 4)))
    assert np.allclose(deg, 90.0, atol=1e-9)
    assert (counts == 375).all()
    trimmed = P.with_trim(np.linspace(-3, 3, 12))
    deg, _ = offsets_to_servos(trimmed, np.zeros((3, 4)))
    assert np.allclose(deg, 90.0 + np.linspace(-3, 3, 12), atol=1e-9)


def test_absolute_feet_api():
    feet = neutral_feet(P)
    assert feet[:, 0] == pytest.approx([60, 60, -P.geometry.height0_mm])
    assert feet[:, 3] == pytest.approx([-60, -60, -P.geometry.height0_mm])
    assert np.allclose(inverse_kinematics(P, feet), theta0(P), atol=1e-12)
    off = np.array([[10.0, 0, 0, 0], [0, 5, 0, 0], [0, 0, 8, 0]])
    assert np.allclose(forward_kinematics(P, inverse_kinematics(P, feet + off)), feet + off, atol=1e-9)


def test_round_trip_ik_fk_1e6_mm():
    rng = np.random.default_rng(1)
    off = rng.uniform([-40, -30, -8], [40, 30, 40], size=(20000, 4, 3)).transpose(0, 2, 1)
    sol = solve(P, off)
    assert sol.ok.mean() > 0.9
    good = sol.ok.all(axis=1)
    back = fk_offsets(P, sol.angles[good])
    assert np.abs(back - off[good]).max() <= 1e-6


def test_round_trip_fk_ik_angles():
    rng = np.random.default_rng(2)
    base = theta0(P)
    angles = base + np.radians(rng.uniform(-25, 25, size=(5000, 3, 4)))
    off = fk_offsets(P, angles)
    sol = solve(P, off)
    assert sol.ok.all()
    assert np.abs(sol.angles - angles).max() < 1e-9


def test_servo_mapping_sign_trim_counts():
    p = P.with_trim([0.5] * 12)
    angles = theta0(p).copy()
    angles[0, 1] += math.radians(10)  # left-rear alpha = joint 3, sign -1
    deg, clipped = joint_to_servo_deg(p, angles)
    assert deg[3] == pytest.approx(90 - 10 + 0.5)
    assert deg[0] == pytest.approx(90.5) and not clipped.any()
    assert np.allclose(servo_deg_to_joint(p, deg), angles)
    assert servo_deg_to_counts(P, np.array([0.0, 90.0, 180.0])).tolist() == [150, 375, 600]
    # Halves round up (C's floor(x + 0.5)), not to even: 1 deg is exactly 152.5 counts.
    half = 180.0 * 2.5 / 450.0
    assert servo_deg_to_counts(P, np.array([half])).tolist() == [153]


def test_clipping_is_flagged_never_silent():
    angles = theta0(P).copy()
    angles[1, 2] += math.radians(100)  # right-front knee, sign -1: 90 - 100 < 10
    deg, clipped = joint_to_servo_deg(P, angles)
    assert clipped.tolist() == [j == 7 for j in range(12)]
    assert deg[7] == 10.0
    with pytest.raises(UnreachableError, match="right-front"):
        ik_offsets(P, fk_offsets(P, angles))


@pytest.mark.parametrize("ik,foot,reason,words", [
    ("paper", (0, 0, 100.0), ABOVE_HIP, "above the hip"),
    ("paper", (0, 0, -20.0), TOO_FAR, "reach"),
    ("paper", (90.0, 0, 0), TOO_FAR, "reach"),
    ("paper", (0, 0, 80.0), FOLDED, "fold"),
    ("paper", (0, 0, 60.0), LIMIT, "servo"),
    ("exact", (0, 0, 100.0), ABOVE_HIP, "above the hip"),
    ("exact", (0, 0, -20.0), TOO_FAR, "reach"),
    ("exact", (0, 20.0, 90.0), FOLDED, "fold"),  # within 12 mm of the roll axis
    ("exact", (0, 0, 60.0), LIMIT, "servo"),
])
def test_unreachable_is_refused_with_reason(ik, foot, reason, words):
    q = P if ik == "exact" else PAPER
    assert q.ik == ik
    off = np.zeros((3, 4))
    off[:, 2] = foot
    sol = solve(q, off)
    assert sol.reason.tolist() == [0, 0, reason, 0]
    assert np.isfinite(sol.angles).all() and np.isfinite(sol.deg).all()
    with pytest.raises(UnreachableError, match=f"leg 2 \\(right-front\\).*{words}"):
        ik_offsets(q, off)
    with pytest.raises(UserError):
        offsets_to_servos(q, off)


def test_non_finite_and_bad_shapes_refused():
    off = np.zeros((3, 4))
    off[0, 0] = np.nan
    with pytest.raises(UnreachableError, match="finite"):
        ik_offsets(P, off)
    with pytest.raises(UserError, match="shape"):
        ik_offsets(P, np.zeros((3, 3)))


def test_random_boxes_mix_reachable_and_unreachable():
    rng = np.random.default_rng(3)
    off = rng.uniform(-np.array([60.0, 60, 110]), [60.0, 60, 110], size=(1000, 4, 3)).transpose(0, 2, 1)
    reason = solve(P, off).reason
    assert 0.2 < (reason == 0).mean() < 0.8
    assert {int(r) for r in np.unique(reason)} == {0, ABOVE_HIP, FOLDED, TOO_FAR, LIMIT}


def _check_batch(off: np.ndarray, single: int) -> None:
    for q in (P, PAPER):
        _check_batch_ik(q, off, single)


def _check_batch_ik(P, off: np.ndarray, single: int) -> None:
    """The properties over a batch of poses (N, 3, 4): never NaN, reachable in limits and exact, unreachable
    refused; and the refusals agree with what the raw formulas (paper or exact) can or cannot do."""
    sol = solve(P, off)
    assert np.isfinite(sol.angles).all() and np.isfinite(sol.deg).all()
    lo, hi = np.array(P.servos.min_deg), np.array(P.servos.max_deg)
    assert ((sol.deg >= lo) & (sol.deg <= hi)).all()
    ok = sol.ok
    assert np.abs(fk_offsets(P, sol.angles) - off).max(axis=-2)[ok].max(initial=0) <= 1e-6
    # Independent of the checks: where refused, the raw paper formulas give NaN, a solution FK does not map
    # back to the target (wrong branch), a servo outside its limits, or a leg longer than allowed.
    with np.errstate(all="ignore"):
        alpha, beta, gamma, L, _, _ = _ik(P.geometry, off, P.ik == "exact")
        raw = np.stack([alpha, beta, gamma], axis=-2)
        raw_deg, clipped = joint_to_servo_deg(P, np.nan_to_num(raw))
        miss = ~(np.abs(fk_offsets(P, raw) - off).max(axis=-2) <= 1e-6)
    leg_clip = clipped.reshape(clipped.shape[:-1] + (4, 3)).any(axis=-1)
    impossible = np.isnan(raw).any(axis=-2) | miss | leg_clip | (L > P.geometry.leg_length_max_mm)
    assert (impossible == ~ok).all()
    # Each pose alone: refused exactly when one of its feet is unreachable.
    for i in range(min(single, len(off))):
        if ok[i].all():
            ik_offsets(P, off[i])
        else:
            with pytest.raises(UnreachableError):
                ik_offsets(P, off[i])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), scale=st.floats(0.2, 1.6))
def test_property_random_targets_vectorised(seed, scale):
    """25 examples x 1000 poses x 4 feet = 10^5 foot targets, boxes from inside to well outside the reach."""
    rng = np.random.default_rng(seed)
    half = np.array([70.0, 60.0, 80.0]) * scale
    off = rng.uniform(-half, half, size=(1000, 4, 3)).transpose(0, 2, 1)
    _check_batch(off, single=200)


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, (3, 4), elements=st.floats(-120, 120, allow_nan=False)))
def test_property_hypothesis_feet(off):
    _check_batch(off[None], single=1)
