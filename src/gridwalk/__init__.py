"""gridwalk: a floor grid to a walking robot, without sensors.

Stages (pure functions over plain data): grid -> learn -> route -> motion -> export.
See docs/interfaces.md for the data that crosses stage and language borders.
"""

__version__ = "0.1.0"
