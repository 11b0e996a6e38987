"""Leg kinematics with the paper's equations, vectorised over any leading batch shape.

Feet are numpy arrays (..., 3, 4): rows x forward, y left, z up (body frame, mm), columns legs
0 left-front, 1 left-rear, 2 right-front, 3 right-rear. Joint angles are (..., 3, 4) in radians, rows
alpha (hip pitch), beta (knee), gamma (hip roll). The paper writes everything in offsets (dx, dy, dz) from
the neutral stance, so the offset functions are the core and the absolute-feet ones wrap them.

The IK is exactly the paper's (so Python, firmware and the authors' robot agree):
    psi   = atan((toeout0 + dy) / (height0 - dz))  left legs,  atan((toeout0 - dy) / (height0 - dz)) right
    gamma = psi - gamma0  (left),  gamma0 - psi  (right)        -> psi = gamma0 +- gamma, the paper's cos()
    L     = sqrt((L0 - dz / cos psi)^2 + dx^2)
    beta  = 2 acos(L / 2d)
    alpha = beta/2 - asin(dx / L)  (front),  beta/2 + asin(dx / L)  (rear)
Its leg-length term ignores the extra length a sideways offset needs (robot.md), so a commanded offset is not
where a real foot ends up.

The exact linkage (profile `ik = "exact"`, `ik_exact` / `fk_exact`): the hip-roll axis runs along x; the
hip-pitch axis sits `hip_offset_mm` from it along the leg's own roll direction, so in the roll plane the foot is
at radius r = hip_offset + A from the roll axis, at roll angle psi from the vertical:
    psi = same as above;   r = hypot(toeout0 +- dy, height0 - dz);   A = r - hip_offset
and L, beta, alpha follow from A and dx as in the paper. At psi = gamma0 both agree (A = L0); a sideways offset
or a lean is where they part (robot.md: a commanded 20 mm lean moved the centre of mass only 13 mm).

`solve` / `ik_offsets` use the profile's IK, and `fk_offsets` is their exact inverse, so firmware, golden vectors
and commanded poses round-trip to 1e-6 mm; `fk_exact` is where a foot physically is, whichever IK drove it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.profile import LEG_IS_FRONT, LEG_IS_LEFT, LEG_NAMES, N_JOINTS, Geometry, RobotProfile

_FRONT = np.array(LEG_IS_FRONT)
_LEFT = np.array(LEG_IS_LEFT)

# Reasons a foot target is refused (0 = reachable).
OK, ABOVE_HIP, FOLDED, TOO_FAR, LIMIT = 0, 1, 2, 3, 4
REASONS = {
    ABOVE_HIP: "foot at or above the hip-roll axis (height0 - dz <= 0)",
    FOLDED: "leg would fold past the hip (L0 - dz/cos(psi) <= 0)",
    TOO_FAR: "beyond the leg's reach (L > leg_length_max_mm)",
    LIMIT: "a servo would leave its limits",
}


class UnreachableError(UserError):
    """A foot target outside the workspace or the servo limits. Never clamped, never NaN."""


@dataclass(frozen=True)
class IKSolution:
    """Vectorised IK outcome: `angles` (..., 3, 4) rad, finite everywhere (neutral where refused);
    `reason` (..., 4) int per leg, 0 where reachable; `deg` (..., 12) servo degrees (neutral where refused)."""

    angles: np.ndarray
    reason: np.ndarray
    deg: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.reason == OK


def neutral_feet(profile: RobotProfile) -> np.ndarray:
    """Body-frame feet of the neutral stance (3, 4): corners (+-sx/2, +-sy/2), z = -height0."""
    g = profile.geometry
    x = np.where(_FRONT, g.feet_spacing_x_mm / 2, -g.feet_spacing_x_mm / 2)
    y = np.where(_LEFT, g.feet_spacing_y_mm / 2, -g.feet_spacing_y_mm / 2)
    return np.stack([x, y, np.full(4, -g.height0_mm)])


def theta0(profile: RobotProfile) -> np.ndarray:
    """Neutral joint angles (3, 4) rad: (alpha0, beta0, 0), taken as the IK of the neutral stance itself so
    that zero offsets give exactly the neutral servo degrees (radians(30) and the IK differ by an ulp)."""
    return _theta0(profile.geometry).copy()


@lru_cache(maxsize=16)
def _theta0(geometry: Geometry) -> np.ndarray:
    alpha, beta, gamma, *_ = _ik(geometry, np.zeros((3, 4)))
    return np.stack([alpha, beta, gamma])


def _ik(g: Geometry, offsets: np.ndarray, exact: bool = False):
    """The IK equations without checks: (alpha, beta, gamma, L, A, den). NaN where outside the domain.
    exact=False: the paper's leg-length term; exact=True: the linkage with the hip-roll offset."""
    d = np.asarray(offsets, dtype=float)
    dx, dy, dz = d[..., 0, :], d[..., 1, :], d[..., 2, :]
    den = g.height0_mm - dz
    lateral = np.where(_LEFT, g.toe_out_mm + dy, g.toe_out_mm - dy)
    psi = np.arctan(lateral / den)
    gamma0 = g.gamma0_rad
    gamma = np.where(_LEFT, psi - gamma0, gamma0 - psi)
    if exact:
        A = np.hypot(lateral, den) - g.hip_offset_mm
    else:
        A = g.L0_mm - dz / np.cos(psi)
    L = np.sqrt(A * A + dx * dx)
    beta = 2.0 * np.arccos(L / (2.0 * g.segment_mm))
    swing = np.arcsin(dx / L)
    alpha = np.where(_FRONT, beta / 2 - swing, beta / 2 + swing)
    return alpha, beta, gamma, L, A, den


def solve(profile: RobotProfile, offsets, ik: str | None = None) -> IKSolution:
    """IK of feet offsets (..., 3, 4) mm that never raises: per-leg reason codes, finite angles everywhere.
    `ik` is "paper" or "exact" (default: the profile's)."""
    d = np.asarray(offsets, dtype=float)
    if d.shape[-2:] != (3, 4):
        raise UserError(f"feet must have shape (..., 3, 4), got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise UnreachableError("foot target is not a finite number")
    exact = (ik or profile.ik) == "exact"
    with np.errstate(all="ignore"):
        alpha, beta, gamma, L, A, den = _ik(profile.geometry, d, exact)
    reason = np.zeros(alpha.shape, dtype=np.int8)
    reason[L > profile.geometry.leg_length_max_mm] = TOO_FAR
    reason[~(A > 0)] = FOLDED
    reason[~(den > 0)] = ABOVE_HIP
    angles = np.stack([alpha, beta, gamma], axis=-2)
    neutral = np.broadcast_to(theta0(profile), angles.shape)
    bad = np.broadcast_to((reason != OK)[..., None, :], angles.shape)
    angles = np.where(bad, neutral, angles)
    deg, clipped = joint_to_servo_deg(profile, angles)
    # A leg is refused if any of its three servos would need clipping.
    leg_clipped = clipped.reshape(clipped.shape[:-1] + (4, 3)).any(axis=-1)
    reason = np.where((reason == OK) & leg_clipped, LIMIT, reason).astype(np.int8)
    bad = np.broadcast_to((reason != OK)[..., None, :], angles.shape)
    angles = np.where(bad, neutral, angles)
    deg, _ = joint_to_servo_deg(profile, angles)
    return IKSolution(angles, reason, deg)


def _refuse(sol: IKSolution, offsets: np.ndarray) -> None:
    if sol.ok.all():
        return
    idx = tuple(int(i) for i in np.argwhere(~sol.ok)[0])
    leg, batch = idx[-1], idx[:-1]
    foot = np.asarray(offsets, dtype=float)[batch][:, leg]
    where = f" (sample {batch[0] if len(batch) == 1 else batch})" if batch else ""
    n = int((~sol.ok).sum())
    more = f"; {n - 1} more unreachable" if n > 1 else ""
    raise UnreachableError(
        f"foot target unreachable{where}: leg {leg} ({LEG_NAMES[leg]}) offset "
        f"({foot[0]:.3f}, {foot[1]:.3f}, {foot[2]:.3f}) mm: {REASONS[int(sol.reason[idx])]}{more}")


def ik_offsets(profile: RobotProfile, offsets, ik: str | None = None) -> np.ndarray:
    """Joint angles (..., 3, 4) rad for feet offsets from the neutral stance; raises UnreachableError."""
    sol = solve(profile, offsets, ik)
    _refuse(sol, offsets)
    return sol.angles


def ik_exact(profile: RobotProfile, offsets) -> np.ndarray:
    """Joint angles (..., 3, 4) rad that put the feet of the exact linkage (hip-roll offset included) at these
    offsets; raises UnreachableError. The profile's `ik` does not matter here."""
    return ik_offsets(profile, offsets, "exact")


def fk_exact(profile: RobotProfile, angles) -> np.ndarray:
    """Where the feet of the exact linkage are (offsets (..., 3, 4) mm) for joint angles (..., 3, 4) rad."""
    return _fk(profile.geometry, angles, exact=True)


def fk_paper(profile: RobotProfile, angles) -> np.ndarray:
    """The exact inverse of the paper's IK equations (not of the physical linkage)."""
    return _fk(profile.geometry, angles, exact=False)


def inverse_kinematics(profile: RobotProfile, feet) -> np.ndarray:
    """Joint angles (..., 3, 4) rad for body-frame feet positions (..., 3, 4) mm; raises UnreachableError."""
    return ik_offsets(profile, np.asarray(feet, dtype=float) - neutral_feet(profile))


def fk_offsets(profile: RobotProfile, angles) -> np.ndarray:
    """Exact inverse of the profile's IK: feet offsets (..., 3, 4) mm from joint angles (..., 3, 4) rad."""
    return _fk(profile.geometry, angles, exact=profile.ik == "exact")


def _fk(g: Geometry, angles, exact: bool) -> np.ndarray:
    a = np.asarray(angles, dtype=float)
    alpha, beta, gamma = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    L = 2.0 * g.segment_mm * np.cos(beta / 2)
    swing = np.where(_FRONT, beta / 2 - alpha, alpha - beta / 2)  # = asin(dx / L)
    dx = L * np.sin(swing)
    A = L * np.cos(swing)  # = L0 - dz / cos(psi)
    psi = np.where(_LEFT, g.gamma0_rad + gamma, g.gamma0_rad - gamma)
    if exact:
        r = g.hip_offset_mm + A  # roll axis to foot in the roll plane
        dz = g.height0_mm - r * np.cos(psi)
        lateral = r * np.sin(psi)
    else:
        dz = (g.L0_mm - A) * np.cos(psi)
        lateral = np.tan(psi) * (g.height0_mm - dz)  # = toeout0 +- dy
    dy = np.where(_LEFT, lateral - g.toe_out_mm, g.toe_out_mm - lateral)
    return np.stack([dx, dy, dz], axis=-2)


def forward_kinematics(profile: RobotProfile, angles) -> np.ndarray:
    """Body-frame feet positions (..., 3, 4) mm from joint angles (..., 3, 4) rad."""
    return fk_offsets(profile, angles) + neutral_feet(profile)


def _per_joint(profile: RobotProfile):
    s = profile.servos
    return (np.array(s.sign, dtype=float), np.array(s.neutral_deg), np.array(s.trim_deg),
            np.array(s.min_deg), np.array(s.max_deg))


def joint_to_servo_deg(profile: RobotProfile, angles) -> tuple[np.ndarray, np.ndarray]:
    """Servo degrees (..., 12) in joint order j = 3*leg + joint, and a same-shape flag of the servos that
    were clipped to their limits: deg = neutral + sign * (theta - theta0) + trim."""
    a = np.asarray(angles, dtype=float)
    rel = np.degrees(a - theta0(profile))
    # (..., 3, 4) -> (..., 4, 3) -> (..., 12): j = 3*leg + joint.
    rel = np.swapaxes(rel, -1, -2).reshape(a.shape[:-2] + (N_JOINTS,))
    sign, neutral, trim, lo, hi = _per_joint(profile)
    deg = neutral + sign * rel + trim
    clipped = (deg < lo) | (deg > hi)
    return np.clip(deg, lo, hi), clipped


def servo_deg_to_joint(profile: RobotProfile, deg) -> np.ndarray:
    """Joint angles (..., 3, 4) rad from servo degrees (..., 12): the inverse of joint_to_servo_deg."""
    sign, neutral, trim, _, _ = _per_joint(profile)
    d = np.asarray(deg, dtype=float)
    rel = sign * (d - neutral - trim)
    rel = np.swapaxes(rel.reshape(d.shape[:-1] + (4, 3)), -1, -2)
    return np.radians(rel) + theta0(profile)


def servo_deg_to_counts(profile: RobotProfile, deg) -> np.ndarray:
    """PCA9685 counts (..., 12) int: c0 + (c180 - c0) * deg / 180, rounded half up (as the C side does)."""
    p = profile.pwm
    x = p.count_0deg + (p.count_180deg - p.count_0deg) * np.asarray(deg, dtype=float) / 180.0
    return np.floor(x + 0.5).astype(np.int64)


def offsets_to_servos(profile: RobotProfile, offsets) -> tuple[np.ndarray, np.ndarray]:
    """Feet offsets (..., 3, 4) -> (servo degrees (..., 12), counts (..., 12)); raises UnreachableError."""
    sol = solve(profile, offsets)
    _refuse(sol, offsets)
    return sol.deg, servo_deg_to_counts(profile, sol.deg)
