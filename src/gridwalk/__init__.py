"""gridwalk: a floor grid to a walking robot, without sensors.

Stages (pure functions over plain data): grid -> learn -> route -> motion -> export.
See docs/interfaces.md for the data that crosses stage and language borders.

The Python API (imported on first use, so `import gridwalk` stays light):
    gridwalk.run(map, **settings) -> gridwalk.Run   learn a map and plan the route (settings as the CLI's)
    Run.save(out), Run.report(), Run.figure(name)   the run folder, its report, one figure
See gridwalk.api for the whole of it.
"""

__version__ = "0.1.0"
__all__ = ["Run", "run"]


def __getattr__(name: str):
    # A re-export on first use: it runs only after this package has loaded, so gridwalk.api (which imports
    # stages that import __version__ from here) forms no import cycle with it.
    if name in __all__:
        import importlib

        return getattr(importlib.import_module("gridwalk.api"), name)
    raise AttributeError(f"module 'gridwalk' has no attribute {name!r}")
