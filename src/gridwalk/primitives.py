"""Robot motion primitives: the names and codes shared by the motion plan, the robot's gaits,
the exported C header and the firmware. The code of a primitive is its index here.

A plan step may also be `stand` (hold the neutral pose, code len(PRIMITIVES), the firmware's stand gait):
calibration plans stand still between their parts so that the robot can be measured."""

PRIMITIVES: tuple[str, ...] = ("forward", "reverse", "turn_left", "turn_right")
CODE: dict[str, int] = {name: i for i, name in enumerate(PRIMITIVES)}
STAND = "stand"
PLAN_STEPS: tuple[str, ...] = PRIMITIVES + (STAND,)
PLAN_CODE: dict[str, int] = {name: i for i, name in enumerate(PLAN_STEPS)}
