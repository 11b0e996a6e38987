"""Robot motion primitives: the names and codes shared by the motion plan, the robot's gaits,
the exported C header and the firmware. The code of a primitive is its index here."""

PRIMITIVES: tuple[str, ...] = ("forward", "reverse", "turn_left", "turn_right")
CODE: dict[str, int] = {name: i for i, name in enumerate(PRIMITIVES)}
