"""Write gw_profile.h and golden/ for a robot profile into OUT with issue B's `gridwalk robot export`.

    python firmware/tools/profile_header.py [PROFILE.toml] OUT
"""
import sys


def export(profile: str | None, out: str) -> None:
    from gridwalk.cli import main
    from gridwalk.robot import DEFAULT_PROFILE

    rc = main(["robot", "export", profile or str(DEFAULT_PROFILE), "--out", out])
    if rc != 0:
        raise SystemExit(f"gridwalk robot export failed ({rc})")


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) == 1:
        export(None, args[0])
    elif len(args) == 2:
        export(args[0], args[1])
    else:
        raise SystemExit("usage: profile_header.py [PROFILE.toml] OUT")
