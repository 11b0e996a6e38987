"""The profile's `[twin]` table as plain data: every physical number of the MuJoCo twin, with its source and
plausible range (docs/interfaces.md, agreement 2). Only the schema lives here; `gridwalk.sim` builds and runs
the model from it (robot/ never imports sim/).

Each field has a kind that says what the twin does with its range:
- "physical": a property of the robot or the floor; `--trials` draws it uniformly from its range.
- "noise": the standard deviation of a per-trial error (servo zero, start position, start heading).
- "numerics": a solver setting; its range is what the convergence check (`--check-dt`) may explore.
- "threshold": a limit of the outcome and fault rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

CONES = ("elliptic", "pyramidal")


def _f(kind: str, lo: float, hi: float, what: str):
    """A [twin] field: its kind, hard bounds (validity, not plausibility: the plausible range is data in the
    profile, with its source) and what it is."""
    return field(metadata={"kind": kind, "lo": lo, "hi": hi, "what": what})


@dataclass(frozen=True)
class Twin:
    """The values of `[twin]` (units in the names). `dataclasses.replace(twin, friction=0.5)` is an override."""

    mass_total_kg: float = _f("physical", 0.05, 20.0, "whole robot, battery included")
    mass_hip_link_kg: float = _f("physical", 0.0, 1.0, "hip-roll link with the hip-pitch servo, per leg")
    mass_upper_link_kg: float = _f("physical", 0.0, 1.0, "upper leg segment with the knee servo, per leg")
    mass_lower_link_kg: float = _f("physical", 0.0, 1.0, "lower leg segment and foot, per leg")
    com_offset_x_mm: float = _f("physical", -100.0, 100.0, "torso centre of mass ahead of the hips' centre")
    com_offset_y_mm: float = _f("physical", -100.0, 100.0, "torso centre of mass left of the hips' centre")
    torso_length_mm: float = _f("physical", 10.0, 1000.0, "torso box, x")
    torso_width_mm: float = _f("physical", 10.0, 1000.0, "torso box, y")
    torso_height_mm: float = _f("physical", 5.0, 500.0, "torso box, z (the hip-roll axes sit in its lower part)")
    foot_radius_mm: float = _f("physical", 0.5, 50.0, "foot sphere at the end of the lower segment")
    friction: float = _f("physical", 0.01, 3.0, "sliding friction foot/floor")
    servo_stall_torque_nm: float = _f("physical", 0.001, 10.0, "servo torque limit")
    servo_kp_nm_per_rad: float = _f("physical", 0.001, 100.0, "servo position gain (torque per rad of error)")
    servo_damping_nms_per_rad: float = _f("physical", 0.0, 10.0, "back-EMF damping: stall torque / no-load speed")
    servo_armature_kgm2: float = _f("physical", 0.0, 1.0, "rotor inertia seen at the output shaft")
    servo_deadband_deg: float = _f("physical", 0.0, 10.0, "command change a servo ignores")
    pwm_clock_error: float = _f("physical", -0.2, 0.2, "PCA9685 oscillator error: pulse widths scale by 1 + this")
    servo_zero_sigma_deg: float = _f("noise", 0.0, 30.0, "servo zero error after trim, per servo (sigma)")
    start_position_sigma_mm: float = _f("noise", 0.0, 1000.0, "start position error, per axis (sigma)")
    start_heading_sigma_deg: float = _f("noise", 0.0, 90.0, "start heading error (sigma)")
    timestep_ms: float = _f("numerics", 0.01, 20.0, "physics time step")
    solver_iterations: int = _f("numerics", 1.0, 1000.0, "constraint solver iterations")
    contact_timeconst_ms: float = _f("numerics", 0.1, 1000.0, "contact softness (solref time constant)")
    contact_dampratio: float = _f("numerics", 0.01, 10.0, "contact damping ratio (solref)")
    settle_s: float = _f("numerics", 0.0, 60.0, "neutral stand before the commands start")
    fall_tilt_deg: float = _f("threshold", 1.0, 180.0, "roll or pitch beyond this is a fall")
    foot_down_mm: float = _f("threshold", 0.0, 50.0, "a foot within this of the floor counts as down")
    fault_min_ms: float = _f("threshold", 0.0, 10000.0, "a fault must last this long to be reported")
    obstacle_height_mm: float = _f("threshold", 1.0, 5000.0, "height of the blocks on H cells")
    cone: str = "elliptic"

    @property
    def torso_mass_kg(self) -> float:
        return self.mass_total_kg - 4 * (self.mass_hip_link_kg + self.mass_upper_link_kg + self.mass_lower_link_kg)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# name -> (kind, hard lower bound, hard upper bound, what it is), in the table's order.
TWIN_FIELDS: dict[str, tuple[str, float, float, str]] = {
    f.name: (f.metadata["kind"], f.metadata["lo"], f.metadata["hi"], f.metadata["what"])
    for f in fields(Twin) if f.metadata}
INTEGER_FIELDS = frozenset(f.name for f in fields(Twin) if f.type in (int, "int") and f.metadata)


def check_twin(values: dict, fail) -> Twin:
    """Plain values (name -> number, plus `cone`) -> Twin; `fail(field, message)` returns the error to raise.
    Unknown and missing fields are refused by name, as is every number outside its hard bounds."""
    known = set(TWIN_FIELDS) | {"cone"}
    for name in sorted(values):
        if name not in known:
            raise fail(name, "is not a known field (misspelt?)")
    out: dict = {}
    for name, (_, lo, hi, _) in TWIN_FIELDS.items():
        if name not in values:
            raise fail(name, "is missing")
        v = values[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise fail(name, f"must be a number, got {v!r}")
        if name in INTEGER_FIELDS and v != int(v):
            raise fail(name, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise fail(name, f"must be in [{lo}, {hi}], got {v!r}")
        out[name] = int(v) if name in INTEGER_FIELDS else float(v)
    cone = values.get("cone", "elliptic")
    if cone not in CONES:
        raise fail("cone", f"must be one of {', '.join(CONES)}, got {cone!r}")
    twin = Twin(**out, cone=cone)
    if twin.torso_mass_kg <= 0:
        raise fail("mass_total_kg", f"must exceed the legs' mass, {twin.mass_total_kg - twin.torso_mass_kg:.4g} kg")
    return twin


def read_twin(reader) -> Twin:
    """The `[twin]` table through the profile's reader (which unwraps `{ value, range, source }` and keeps
    each value's provenance under "twin.<name>"); unknown fields are refused by name."""
    values = {name: reader.raw(name) for name in TWIN_FIELDS}
    values["cone"] = reader.raw("cone", "elliptic")
    reader.done()
    return check_twin(values, reader.fail)


def ranges(profile) -> dict[str, tuple[float, float]]:
    """The plausible range of every `[twin]` value that states one (from the profile's provenance)."""
    out = {}
    for name in TWIN_FIELDS:
        about = profile.about(f"twin.{name}")
        if about is not None and about.range is not None:
            out[name] = (float(about.range[0]), float(about.range[1]))
    return out
