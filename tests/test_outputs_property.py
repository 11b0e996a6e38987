"""The output-folder rule as a property: for random folder layouts of a user's files, folders, links and
repositories, no gridwalk command (run, batch, robot export, and runs.atomic_dir, through which firmware build,
sim, twin, report and calibrate write) deletes or changes a file it did not write, wherever --out points.
With --force only files inside the replaced folder may go, and never a folder holding the inputs or a .git."""

import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridwalk import runs
from gridwalk.cli import main
from gridwalk.errors import UserError

NAMES = ["a", "b", "runs", "out", "firmware", "x y", "é", ".git", "map.txt", "plan.json", "manifest.json"]
MAP = "SFG\n"

entry = st.tuples(st.lists(st.sampled_from(NAMES), min_size=1, max_size=3),
                  st.sampled_from(["file", "dir", "link"]), st.binary(max_size=8))
target = st.one_of(st.lists(st.sampled_from(NAMES + ["new", "..", "."]), min_size=1, max_size=3),
                   st.just(["<map dir>"]), st.just(["<a gridwalk folder>"]))
command = st.tuples(st.sampled_from(["run", "run", "batch", "export", "atomic", "user-edit"]), target,
                    st.booleans())


def build_layout(root: Path, entries) -> None:
    for parts, kind, data in entries:
        p = root.joinpath(*parts)
        if os.path.lexists(p):
            continue
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            if kind == "file":
                p.write_bytes(data)
            elif kind == "dir":
                p.mkdir()
            else:  # a link to a folder of the layout (or to nothing)
                os.symlink(root / parts[0] if len(parts) > 1 else root / "nowhere", p)
        except (FileExistsError, NotADirectoryError):
            pass  # a file where a folder was wanted: that layout simply does not have it


def user_files(root: Path) -> dict[str, object]:
    """Every file and link in the layout (never following links), with its content."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for n in dirs + files:
            p = Path(dirpath) / n
            if p.is_symlink():
                out[str(p.relative_to(root))] = ("link", os.readlink(p))
            elif p.is_file():
                out[str(p.relative_to(root))] = ("file", p.read_bytes())
    return out


def gridwalk_folders(root: Path) -> list[Path]:
    return sorted(Path(d) for d, _, files in os.walk(root) if "manifest.json" in files
                  and runs.read_manifest(Path(d)) is not None)


def _inside(rel: str, folder: Path, root: Path) -> bool:
    p = Path(os.path.abspath(root / rel))
    return folder == p or folder in p.parents


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(entry, max_size=10), st.sampled_from(["", "a", "out", "a/b"]), st.lists(command, min_size=1,
                                                                                           max_size=4))
def test_no_command_loses_a_users_file(entries, map_dir, commands):
    with tempfile.TemporaryDirectory() as t:
        world = Path(t) / "world"
        world.mkdir()
        build_layout(world, entries)
        mp = world / map_dir / "m.txt"
        try:
            mp.parent.mkdir(parents=True, exist_ok=True)
            mp.write_text(MAP)
        except (FileExistsError, NotADirectoryError):
            mp = world / "m.txt"
            if os.path.lexists(mp):
                return
            mp.write_text(MAP)
        mine = user_files(world)  # everything the user has before gridwalk runs
        ours: set[str] = set()  # what gridwalk wrote (files in its folders)
        cwd = os.getcwd()
        os.chdir(world)
        try:
            for kind, parts, force in commands:
                if parts == ["<map dir>"]:
                    out = os.path.relpath(mp.parent, world)
                elif parts == ["<a gridwalk folder>"]:
                    found = gridwalk_folders(world)
                    out = os.path.relpath(found[0], world) if found else "out"
                else:
                    out = os.path.join(*parts)
                if kind == "user-edit":  # the user drops a note into a gridwalk folder: now it is theirs
                    for f in gridwalk_folders(world)[:1]:
                        note = f / "note.txt"
                        if not os.path.lexists(note):
                            note.write_text("mine")
                            mine[str(note.relative_to(world))] = ("file", b"mine")
                    continue
                flag = ["--force"] if force else []
                argv = {"run": ["run", "--no-report", "--map", str(mp.relative_to(world)), "--out", out, *flag],
                        "batch": ["batch", str(mp.relative_to(world)), "--out", out, *flag],
                        "export": ["robot", "export", "--out", out, *flag]}.get(kind)
                real_out = Path(os.path.abspath(world / out))
                if argv is not None:
                    code = main(argv)
                    assert code in (0, 2), (argv, code)
                else:
                    try:
                        with runs.atomic_dir(world / out, kind="part", force=force) as tmp:
                            (tmp / "result.txt").write_text("gridwalk")
                        code = 0
                    except UserError:
                        code = 2
                if code == 0 and force:
                    # --force may replace the user's files inside out, and only there
                    for rel in [r for r in mine if _inside(r, real_out, world)]:
                        assert kind not in ("run", "batch") or (world / rel).resolve() != mp.resolve()
                        del mine[rel]
                now = user_files(world)
                for rel, what in mine.items():
                    assert now.get(rel) == what, (argv or kind, out, rel)
                ours |= set(now) - set(mine)
            assert not [n for n in os.listdir(world) if ".tmp-" in n or ".old-" in n]
        finally:
            os.chdir(cwd)
