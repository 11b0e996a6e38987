"""Write gw_profile.h (and golden/ when available) for a robot profile into OUT.

    python firmware/tools/profile_header.py [PROFILE.toml] OUT

Uses issue B's `gridwalk robot export` when the package has it; until then the temporary stand-in
stub_profile.py beside this file (same numbers, straight from gridwalk.robot).
"""
import sys
from pathlib import Path


def export(profile: str | None, out: str) -> str:
    """Returns which writer was used: "robot-export" or "stub"."""
    from gridwalk.robot import DEFAULT_PROFILE
    prof = profile or str(DEFAULT_PROFILE)
    try:
        from gridwalk.robot import cli as robot_cli  # noqa: F401  (issue B)
        has_export = True
    except ImportError:
        has_export = False
    if has_export:
        from gridwalk.cli import main
        rc = main(["robot", "export", prof, "--out", out])
        if rc != 0:
            raise SystemExit(rc)
        return "robot-export"
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import stub_profile
    stub_profile.main(out, prof)
    return "stub"


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) == 1:
        export(None, args[0])
    elif len(args) == 2:
        export(args[0], args[1])
    else:
        raise SystemExit("usage: profile_header.py [PROFILE.toml] OUT")
