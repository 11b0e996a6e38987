"""The twin's model: built from the profile with MjSpec, feet where the exact linkage puts them, obstacles on the
H cells, and the servo-command mapping (counts -> joint angles) the inverse of the profile's."""
import math

import mujoco
import numpy as np
import pytest

from gridwalk.robot import load_profile, neutral_feet, offsets_to_servos
from gridwalk.robot.kinematics import fk_exact, ik_exact, ik_offsets, servo_deg_to_joint, theta0
from gridwalk.robot.twin import TWIN_FIELDS, ranges
from gridwalk.sim.drivers import counts_to_joint
from gridwalk.sim.model import NAMES, build_model, cell_centre

PAPER = ("SFFF", "FHFH", "FFFH", "HFFG")


@pytest.fixture(scope="module")
def profile():
    return load_profile()


def _feet_in_torso(model, data):
    torso = model.body(NAMES.torso).id
    R = data.xmat[torso].reshape(3, 3)
    out = np.empty((3, 4))
    for leg, name in enumerate(NAMES.feet):
        site = model.site(name.replace("_foot", "_foot_site")).id
        out[:, leg] = R.T @ (data.site_xpos[site] - data.xpos[torso]) * 1000.0
    return out


def test_profile_twin_table_has_every_physical_number_with_range_and_source(profile):
    assert profile.twin is not None
    rng = ranges(profile)
    for name in TWIN_FIELDS:
        about = profile.about(f"twin.{name}")
        assert about is not None and about.source, name
        assert name in rng and rng[name][0] <= getattr(profile.twin, name) <= rng[name][1], name
    assert abs(profile.twin.mass_total_kg - 0.45) < 1e-12
    assert profile.twin.servo_stall_torque_nm == pytest.approx(0.18)


def test_model_builds_with_the_profile_mass_and_joints(profile):
    model, spec = build_model(profile, profile.twin)
    assert model.nu == 12 and model.njnt == 13  # free joint + 12 hinges
    torso = model.body(NAMES.torso).id
    assert model.body_subtreemass[torso] == pytest.approx(profile.twin.mass_total_kg)
    # actuator j drives joint j of the profile's order (3 * leg + joint)
    for j, name in enumerate(NAMES.joints):
        assert model.joint(model.actuator_trnid[j, 0]).name == name
        assert model.actuator_forcerange[j, 1] == pytest.approx(profile.twin.servo_stall_torque_nm)
    assert "<mujoco" in spec.to_xml()


def test_feet_sit_where_the_exact_linkage_says(profile):
    """Model feet vs kinematics.fk_exact within 0.5 mm over random reachable poses, and exactly on target when
    the exact IK drives them; the paper's approximate IK is reported, not hidden (millimetres off sideways)."""
    model, _ = build_model(profile, profile.twin)
    data = mujoco.MjData(model)
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in NAMES.joints]
    rng = np.random.default_rng(1)
    corner = neutral_feet(profile)

    def model_feet(angles):
        data.qpos[:] = model.qpos0
        data.qpos[qadr] = (angles - theta0(profile)).T.reshape(12)  # joint order 3 * leg + joint
        mujoco.mj_kinematics(model, data)
        return _feet_in_torso(model, data)

    worst_fk = worst_exact = worst_paper = 0.0
    for _ in range(40):
        off = np.vstack([rng.uniform(-30, 30, 4), rng.uniform(-12, 12, 4), rng.uniform(-5, 25, 4)])
        paper = ik_offsets(profile, off, "paper")
        feet = model_feet(paper)
        worst_fk = max(worst_fk, float(np.abs(feet - (corner + fk_exact(profile, paper))).max()))
        worst_paper = max(worst_paper, float(np.abs(feet - (corner + off)).max()))
        worst_exact = max(worst_exact, float(np.abs(model_feet(ik_exact(profile, off)) - (corner + off)).max()))
    print(f"model feet vs fk_exact {worst_fk:.1e} mm, vs exact-IK targets {worst_exact:.1e} mm; "
          f"the paper IK misses its targets by up to {worst_paper:.2f} mm")
    assert worst_fk < 0.5 and worst_exact < 0.5
    assert worst_paper > 0.5  # the approximation is real, and the twin shows it


def test_counts_map_back_to_the_commanded_joints(profile):
    """The drivers' inverse servo mapping undoes joint -> servo degrees -> counts up to one count (0.4 deg)."""
    rng = np.random.default_rng(2)
    off = np.vstack([rng.uniform(-30, 30, 4), rng.uniform(-10, 10, 4), rng.uniform(0, 30, 4)])
    deg, counts = offsets_to_servos(profile, off)
    want = (servo_deg_to_joint(profile, deg) - theta0(profile)).T.reshape(12)
    got = counts_to_joint(profile, counts)
    step = math.radians(180.0 / (profile.pwm.count_180deg - profile.pwm.count_0deg))
    assert np.abs(got - want).max() <= 0.5 * step + 1e-12


def test_obstacles_sit_exactly_on_the_h_cells(profile):
    model, _ = build_model(profile, profile.twin, PAPER)
    cell = profile.cell_size_mm / 1000.0
    blocks = {model.geom(g).name: g for g in range(model.ngeom) if model.geom(g).name.startswith("obstacle_")}
    want = {f"obstacle_{r}_{c}" for r, row in enumerate(PAPER) for c, ch in enumerate(row) if ch == "H"}
    assert set(blocks) == want
    for name, g in blocks.items():
        r, c = map(int, name.split("_")[1:])
        x, y = cell_centre((4, 4), (r, c), profile.cell_size_mm)
        assert model.geom_pos[g][:2] == pytest.approx([x, y], abs=1e-12)
        assert model.geom_size[g][:2] == pytest.approx([cell / 2, cell / 2], abs=1e-12)
        assert model.geom_pos[g][2] - model.geom_size[g][2] == pytest.approx(0.0, abs=1e-12)  # on the floor
    # start and goal markers at their cells' centres, visual only
    for name, cellrc in (("start_marker", (0, 0)), ("goal_marker", (3, 3))):
        g = model.geom(name).id
        assert model.geom_pos[g][:2] == pytest.approx(cell_centre((4, 4), cellrc, profile.cell_size_mm))
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
