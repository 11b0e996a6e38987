"""The MuJoCo model, built in code with `mujoco.MjSpec` from the robot profile, its `[twin]` table and a grid.

Robot (body frame of the IK: +x forward, +y left, +z up, origin between the hip-roll axes at hip height):
each leg hangs from a hip-roll hinge (axis x) at (+-sx/2, +-(sy/2 - toe_out), 0), tilted outward by gamma0 at
rest; the hip-pitch hinge sits `hip_offset` further down the rolled leg; upper and lower segments of length d
meet at the knee; a foot sphere is centred at the lower segment's end. Every joint's position is zero at the
neutral stance and equals (theta - theta0) of the profile's joint order otherwise (alpha, beta, gamma), so
servo commands map onto `ctrl` directly. Front knees point back, rear knees forward, as the paper's
alpha = beta/2 -+ asin(dx/L) implies. The linkage is exact (hip-roll offset included): feet land where
`kinematics.fk_exact` says, which is not where the paper's approximate IK assumed (docs/twin.md).

World: x along the map's columns, y towards its first line, origin at the grid's lower-left corner, so a cell
(row, col) has its centre at ((col + 0.5) c, (rows - row - 0.5) c) (the paper's Table I axes). H cells carry
obstacle blocks of exactly the cell's size; cell lines, start and goal markers are visual only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gridwalk.robot.kinematics import theta0
from gridwalk.robot.profile import LEG_IS_FRONT, LEG_IS_LEFT, RobotProfile
from gridwalk.robot.twin import Twin

MM = 1e-3
_SHORT = ("lf", "lr", "rf", "rr")
# Contact groups: robot geoms touch the world, never each other (legs pass close to the torso by design).
ROBOT_TYPE, ROBOT_AFFINITY = 2, 1
WORLD_TYPE, WORLD_AFFINITY = 1, 2
# Heading name -> yaw (rad) in the world frame above.
HEADING_YAW = {"Right": 0.0, "Up": math.pi / 2, "Left": math.pi, "Down": -math.pi / 2}


def _quat_axis(axis: str, angle: float) -> list[float]:
    h = angle / 2
    q = [math.cos(h), 0.0, 0.0, 0.0]
    q["xyz".index(axis) + 1] = math.sin(h)
    return q


def cell_centre(grid_shape: tuple[int, int], cell: tuple[int, int], cell_mm: float) -> tuple[float, float]:
    """World (x, y) in metres of a cell's centre."""
    rows, _ = grid_shape
    r, c = cell
    return ((c + 0.5) * cell_mm * MM, (rows - r - 0.5) * cell_mm * MM)


def world_to_cell(grid_shape: tuple[int, int], xy, cell_mm: float) -> tuple[int, int] | None:
    """The (row, col) under a world point, None if it is off the grid."""
    rows, cols = grid_shape
    c = math.floor(xy[0] / (cell_mm * MM))
    r = rows - 1 - math.floor(xy[1] / (cell_mm * MM))
    return (r, c) if 0 <= r < rows and 0 <= c < cols else None


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> list[float]:
    return [m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12]


def _rod_inertia(m: float, length: float, r: float) -> list[float]:
    """A rod along z: its two transverse moments and the axial one."""
    t = m * (3 * r * r + length * length) / 12
    return [t, t, m * r * r / 2]


@dataclass(frozen=True)
class Names:
    """What the runner looks up in the compiled model."""

    torso: str = "torso"
    joints: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in _SHORT for j in ("alpha", "beta", "gamma"))
    feet: tuple[str, ...] = tuple(f"{leg}_foot" for leg in _SHORT)
    floor: str = "floor"


NAMES = Names()


def build_spec(profile: RobotProfile, twin: Twin, grid_rows: tuple[str, ...] | None = None,
               start_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    """The whole scene as an MjSpec: robot at start_xy_yaw (m, m, rad) and the grid (None: open floor)."""
    from gridwalk.sim import import_mujoco

    mujoco = import_mujoco()

    g = profile.geometry
    d = g.segment_mm * MM
    hip_off = g.hip_offset_mm * MM
    foot_r = twin.foot_radius_mm * MM
    spec = mujoco.MjSpec()
    spec.modelname = f"gridwalk_{profile.name}"
    spec.compiler.degree = False
    o = spec.option
    o.timestep = twin.timestep_ms * MM
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if twin.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    o.iterations = int(twin.solver_iterations)
    # Contact softness on every geom that touches (MuJoCo mixes the two geoms' solref; all are equal here).
    spec.default.geom.solref = [twin.contact_timeconst_ms * MM, twin.contact_dampratio]
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480

    world = spec.worldbody
    world.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    floor_rgba = [0.82, 0.80, 0.74, 1]
    if grid_rows is None:
        extent = 5.0
        centre = (0.0, 0.0)
    else:
        rows, cols = len(grid_rows), len(grid_rows[0])
        cell = profile.cell_size_mm * MM
        centre = (cols * cell / 2, rows * cell / 2)
        extent = max(rows, cols) * cell + 1.0
    world.add_geom(name=NAMES.floor, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[extent, extent, 0.05],
                   pos=[centre[0], centre[1], 0], rgba=floor_rgba, friction=[twin.friction, 0.005, 0.0001],
                   contype=WORLD_TYPE, conaffinity=WORLD_AFFINITY, condim=3)
    if grid_rows is not None:
        _add_grid(spec, grid_rows, cell, twin)

    # Robot. The torso starts with its hip axes at standing height (feet just touching the floor).
    x0, y0, yaw0 = start_xy_yaw
    z0 = g.height0_mm * MM + foot_r + 0.002
    torso = world.add_body(name=NAMES.torso, pos=[x0, y0, z0], quat=_quat_axis("z", yaw0))
    torso.add_freejoint(name="root")
    tl, tw, th = twin.torso_length_mm * MM, twin.torso_width_mm * MM, twin.torso_height_mm * MM
    # The hip-roll axes sit a quarter of the way up the box (servos under the deck, electronics above).
    tz = th / 4
    torso.explicitinertial = True
    torso.mass = twin.torso_mass_kg
    torso.ipos = [twin.com_offset_x_mm * MM, twin.com_offset_y_mm * MM, tz]
    torso.inertia = _box_inertia(twin.torso_mass_kg, tl, tw, th)
    torso.add_geom(name="torso_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[tl / 2, tw / 2, th / 2],
                   pos=[0, 0, tz], rgba=[0.25, 0.35, 0.55, 1], contype=ROBOT_TYPE, conaffinity=ROBOT_AFFINITY,
                   mass=0)
    torso.add_site(name="imu", pos=[0, 0, 0])

    hx, hy = g.feet_spacing_x_mm / 2 * MM, (g.feet_spacing_y_mm / 2 - g.toe_out_mm) * MM
    a0, b0, gam0 = theta0(profile)[:, 0]
    gamma0 = g.gamma0_rad
    s = profile.servos
    for leg in range(4):
        front, left = LEG_IS_FRONT[leg], LEG_IS_LEFT[leg]
        name = _SHORT[leg]
        # Joint ranges: what the servo limits allow, in joint angles.
        rng = []
        for joint in range(3):
            j = 3 * leg + joint
            lo = s.sign[j] * (s.min_deg[j] - s.neutral_deg[j] - s.trim_deg[j])
            hi = s.sign[j] * (s.max_deg[j] - s.neutral_deg[j] - s.trim_deg[j])
            rng.append(sorted((math.radians(lo), math.radians(hi))))
        roll = torso.add_body(name=f"{name}_hip", pos=[hx if front else -hx, hy if left else -hy, 0],
                              quat=_quat_axis("x", gamma0 if left else -gamma0))
        roll.add_joint(name=f"{name}_gamma", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0], range=rng[2])
        roll.explicitinertial = True
        roll.mass = twin.mass_hip_link_kg
        roll.ipos = [0, 0, -hip_off]
        roll.inertia = _box_inertia(twin.mass_hip_link_kg, 0.023, 0.012, 0.029)  # an MG90S case
        roll.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.0115, 0.006, 0.0145], pos=[0, 0, -hip_off / 2],
                      rgba=[0.15, 0.15, 0.15, 1], contype=ROBOT_TYPE, conaffinity=ROBOT_AFFINITY, mass=0)

        sgn = 1.0 if front else -1.0
        upper = roll.add_body(name=f"{name}_upper", pos=[0, 0, -hip_off], quat=_quat_axis("y", sgn * a0))
        upper.add_joint(name=f"{name}_alpha", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, sgn, 0], range=rng[0])
        upper.explicitinertial = True
        upper.mass = twin.mass_upper_link_kg
        upper.ipos = [0, 0, -0.6 * d]  # the knee servo sits near the knee
        upper.inertia = _rod_inertia(twin.mass_upper_link_kg, d, 0.008)
        upper.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -d], size=[0.005, 0, 0],
                       rgba=[0.9, 0.9, 0.9, 1], contype=ROBOT_TYPE, conaffinity=ROBOT_AFFINITY, mass=0)

        lower = upper.add_body(name=f"{name}_lower", pos=[0, 0, -d], quat=_quat_axis("y", -sgn * b0))
        lower.add_joint(name=f"{name}_beta", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -sgn, 0], range=rng[1])
        lower.explicitinertial = True
        lower.mass = twin.mass_lower_link_kg
        lower.ipos = [0, 0, -0.6 * d]
        lower.inertia = _rod_inertia(max(twin.mass_lower_link_kg, 1e-6), d, 0.005)
        lower.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -(d - foot_r)],
                       size=[0.004, 0, 0], rgba=[0.9, 0.9, 0.9, 1], contype=ROBOT_TYPE,
                       conaffinity=ROBOT_AFFINITY, mass=0)
        lower.add_geom(name=NAMES.feet[leg], type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[foot_r, 0, 0],
                       pos=[0, 0, -d], rgba=[0.8, 0.3, 0.2, 1], contype=ROBOT_TYPE, conaffinity=ROBOT_AFFINITY,
                       friction=[twin.friction, 0.005, 0.0001], condim=3, mass=0)
        lower.add_site(name=f"{name}_foot_site", pos=[0, 0, -d])

    # Servos: a position loop saturating at the stall torque; the back-EMF damping and the rotor inertia
    # belong to the joint (outside the saturation, as in a DC motor's torque-speed line).
    for jn in NAMES.joints:
        joint = spec.joint(jn)
        joint.damping = [twin.servo_damping_nms_per_rad, 0.0, 0.0]
        joint.armature = twin.servo_armature_kgm2
        act = spec.add_actuator(name=jn, target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=twin.servo_kp_nm_per_rad, kv=0.0)
        act.forcelimited = True
        act.forcerange = [-twin.servo_stall_torque_nm, twin.servo_stall_torque_nm]
        act.ctrllimited = False
    return spec


def _add_grid(spec, rows: tuple[str, ...], cell: float, twin: Twin) -> None:
    from gridwalk.sim import import_mujoco

    mujoco = import_mujoco()

    world = spec.worldbody
    n_rows, n_cols = len(rows), len(rows[0])
    visual = dict(contype=0, conaffinity=0, group=1)
    line = 0.004
    for i in range(n_rows + 1):
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[n_cols * cell / 2, line / 2, 0.0005],
                       pos=[n_cols * cell / 2, i * cell, 0.0005], rgba=[0.1, 0.1, 0.1, 1], **visual)
    for j in range(n_cols + 1):
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[line / 2, n_rows * cell / 2, 0.0005],
                       pos=[j * cell, n_rows * cell / 2, 0.0005], rgba=[0.1, 0.1, 0.1, 1], **visual)
    h = twin.obstacle_height_mm * MM
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            x, y = (c + 0.5) * cell, (n_rows - r - 0.5) * cell
            if ch == "H":
                world.add_geom(name=f"obstacle_{r}_{c}", type=mujoco.mjtGeom.mjGEOM_BOX,
                               size=[cell / 2, cell / 2, h / 2], pos=[x, y, h / 2], rgba=[0.55, 0.2, 0.2, 1],
                               contype=WORLD_TYPE, conaffinity=WORLD_AFFINITY, condim=3,
                               friction=[twin.friction, 0.005, 0.0001])
            elif ch in "SG":
                rgba = [0.2, 0.6, 0.2, 0.6] if ch == "G" else [0.2, 0.3, 0.8, 0.6]
                world.add_geom(name="goal_marker" if ch == "G" else "start_marker",
                               type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[cell / 6, 0.0005, 0],
                               pos=[x, y, 0.0006], rgba=rgba, **visual)


def build_model(profile: RobotProfile, twin: Twin, grid_rows=None, start_xy_yaw=(0.0, 0.0, 0.0)):
    """Compiled (MjModel, spec)."""
    spec = build_spec(profile, twin, grid_rows, start_xy_yaw)
    return spec.compile(), spec
