"""Output folders: written atomically, marked by a manifest, replaced only by gridwalk and only when every
file in them is one gridwalk wrote (docs/outputs.md).

A folder gridwalk writes (a run folder, a batch folder, RUN_DIR/firmware, RUN_DIR/twin, ...) is built in a
private temporary sibling `.NAME.tmp-*`, gets a `manifest.json` listing every file (size and SHA-256) and
folder in it, and is then renamed into place. A subfolder that has its own manifest is a *part*: the parent's
manifest names it and the part vouches for its own content. An existing folder is replaced only when

  - it is not a symbolic link, not `/`, the home folder, nor the current folder or one containing it, and
  - it is empty, or it carries a gridwalk manifest and holds nothing outside it: no file the manifest does not
    list, no listed file changed since, no symbolic link, FIFO or device anywhere in it.

`force=True` replaces a folder that fails the second rule, never one that fails the first, nor one that holds
a `.git` or any of the command's input files. Temporary folders of killed runs are removed by the next run
into the same parent (each is locked by its live owner); SIGTERM and SIGHUP remove them on the way out.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import stat
from contextlib import contextmanager
from pathlib import Path

from gridwalk import __version__
from gridwalk.errors import UserError

MANIFEST = "manifest.json"
TOOL = "gridwalk"
NAME_MAX_BYTES = 200  # a folder name, leaving room for the `.NAME.tmp-*` sibling inside the 255-byte limit
_TEMP_RE = re.compile(r"^\..+\.(tmp|old)-[0-9a-f]{16}$")
_OLD_MARK = ".gridwalk-old"
_HELD: set[tuple[int, int]] = set()  # (device, inode) of the temporary folders this process owns


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised in the main thread so that `with` blocks clean up their temporary folders."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, frame):
    signal.signal(signum, signal.SIG_DFL)  # a second signal ends the process at once
    raise Terminated(signum)


def install_signal_handlers() -> None:
    """SIGTERM and SIGHUP end gridwalk through its normal clean-up (called by the CLI's main)."""
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _on_signal)


# ----------------------------------------------------------------------------------------------------------
# Names and the checks done before any work

def safe_name(stem: str, fallback: str = "map") -> str:
    """A folder name made from a file's stem: no separators or control characters, no leading dot (so never
    `.`, `..` or a hidden name), at most NAME_MAX_BYTES, `fallback` when nothing is left."""
    s = "".join(c if c.isprintable() and c not in "/\\" else "_" for c in stem)
    s = s.lstrip(". ").rstrip(" ")
    while len(s.encode("utf-8", "surrogateescape")) > NAME_MAX_BYTES:
        s = s[:-1]
    return s or fallback


def _home() -> Path | None:
    try:
        return Path.home().resolve()
    except (RuntimeError, KeyError, OSError):
        return None


def _is_within(p: Path, folder: Path) -> bool:
    return p == folder or folder in p.parents


def _git_inside(folder: Path) -> Path | None:
    for root, dirs, files in os.walk(folder):  # os.walk does not follow symbolic links
        if ".git" in dirs or ".git" in files:
            return Path(root) / ".git"
    return None


def _protected(out: Path, label: str) -> None:
    """Folders never replaced, --force or not."""
    real = out.resolve()
    cwd = Path.cwd().resolve()
    home = _home()
    if real == Path(real.anchor):
        raise UserError(f"{label}: is the root folder; give a folder of its own, e.g. --out runs/NAME")
    if home is not None and _is_within(home, real):
        raise UserError(f"{label}: is the home folder or holds it; give a folder of its own, e.g. --out runs/NAME")
    if _is_within(cwd, real):
        raise UserError(f"{label}: is the current folder or holds it; give a folder of its own, "
                        "e.g. --out runs/NAME")


def check_out_dir(out: str | Path, *, force: bool = False, inputs=(), label: str | None = None,
                  kind: str | None = None, _locked: bool = False) -> Path:
    """Refuse, before any work is done, an output path that cannot become (or replace) a gridwalk folder.
    Returns the path. `inputs`: the command's input files (never inside a folder replaced by --force)."""
    p = Path(out)
    label = label or f"out {out}"
    name = Path(os.path.abspath(p)).name
    if not name:
        raise UserError(f"{label}: is the root folder; give a folder of its own, e.g. --out runs/NAME")
    if len(name.encode("utf-8", "surrogateescape")) > NAME_MAX_BYTES:
        raise UserError(f"{label}: the folder name is {len(name.encode('utf-8', 'surrogateescape'))} bytes "
                        f"long; at most {NAME_MAX_BYTES}")
    if p.is_symlink():
        raise UserError(f"{label}: is a symbolic link; gridwalk does not write through links "
                        "(give the folder itself, or another name)")
    if os.path.lexists(p):
        if not p.is_dir():
            raise UserError(f"{label}: exists and is not a folder")
        _protected(p, label)
        clean_stale_tree(p)  # a dead run's temporary subfolder is gridwalk's own litter, not the user's file
        # Read under the parent's lock: another run may be switching this very folder.
        fd = None if _locked else _lock_parent(Path(os.path.abspath(p)).parent)
        try:
            check_replaceable(p, force=force, inputs=inputs, label=label, kind=kind)
        finally:
            if fd is not None:
                os.close(fd)
    else:
        parent = Path(os.path.abspath(p)).parent
        probe = parent
        while not os.path.lexists(probe):
            probe = probe.parent
        if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
            raise UserError(f"{label}: cannot create folders in {probe}")
    return p


# ----------------------------------------------------------------------------------------------------------
# Manifests

def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(folder: Path) -> dict | None:
    """The gridwalk manifest of a folder, or None when it has none (or a file of that name that is not one)."""
    p = folder / MANIFEST
    try:
        st = p.lstat()
        if not stat.S_ISREG(st.st_mode) or st.st_size > 64 << 20:
            return None
        m = json.loads(p.read_bytes())
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or m.get("tool") != TOOL or m.get("complete") is not True:
        return None
    files, folders, parts = m.get("files"), m.get("folders"), m.get("parts")
    if not (isinstance(files, dict) and isinstance(folders, list) and isinstance(parts, list)):
        return None
    return m


def build_manifest(folder: Path, kind: str) -> dict:
    """Every file and folder under `folder` (written by gridwalk); subfolders with their own manifest are parts."""
    files: dict[str, dict] = {}
    folders: list[str] = []
    parts: list[str] = []

    def walk(d: Path, rel: str) -> None:
        for e in sorted(os.scandir(d), key=lambda e: e.name):
            r = f"{rel}{e.name}"
            if r == MANIFEST:
                continue
            if e.is_dir(follow_symlinks=False):
                if read_manifest(Path(e.path)) is not None:
                    parts.append(r)
                else:
                    folders.append(r)
                    walk(Path(e.path), r + "/")
            elif e.is_file(follow_symlinks=False):
                files[r] = {"bytes": e.stat(follow_symlinks=False).st_size, "sha256": _sha256(Path(e.path))}
            # gridwalk writes no links, FIFOs or devices; none can be in a folder it built

    walk(folder, "")
    return {"tool": TOOL, "version": __version__, "kind": kind, "complete": True,
            "files": files, "folders": folders, "parts": parts}


def _write_json_atomic(path: Path, obj: dict) -> None:
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}")
    try:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def foreign_content(folder: Path, _shown: str = "") -> str | None:
    """None when everything in `folder` is gridwalk's (per its manifest, recursively through its parts), else
    what is not, in words."""
    m = read_manifest(folder)
    if m is None:
        return (f"holds {_shown}, which has no gridwalk manifest.json" if _shown else
                "has no gridwalk manifest.json, so gridwalk did not write it")
    files, folders, parts = m["files"], set(m["folders"]), set(m["parts"])

    def walk(d: Path, rel: str) -> str | None:
        for e in sorted(os.scandir(d), key=lambda e: e.name):
            r = f"{rel}{e.name}"
            shown = _shown + r
            if r == MANIFEST:
                continue
            if e.is_symlink():
                return f"holds {shown}, a symbolic link gridwalk did not make"
            if e.is_dir(follow_symlinks=False):
                if r in parts:
                    why = foreign_content(Path(e.path), shown + "/")
                    if why is not None:
                        return why
                elif r in folders:
                    why = walk(Path(e.path), r + "/")
                    if why is not None:
                        return why
                else:
                    return f"holds {shown}/, which gridwalk did not write"
            elif e.is_file(follow_symlinks=False):
                want = files.get(r)
                if not isinstance(want, dict):
                    return f"holds {shown}, which gridwalk did not write"
                if e.stat(follow_symlinks=False).st_size != want.get("bytes") or \
                        _sha256(Path(e.path)) != want.get("sha256"):
                    return f"holds {shown}, changed since gridwalk wrote it"
            else:
                return f"holds {shown}, which is not a regular file"
        return None

    try:
        return walk(folder, "")
    except OSError as e:
        return f"cannot be read completely ({e.strerror or e})"


def _is_empty_dir(p: Path) -> bool:
    try:
        with os.scandir(p) as it:
            return next(it, None) is None
    except OSError:
        return False


def check_replaceable(out: Path, *, force: bool = False, inputs=(), label: str | None = None,
                      kind: str | None = None) -> None:
    """Raise UserError unless the existing folder `out` may be replaced (see the module's rules); with `kind`,
    only by a folder of the same kind (a run folder only by a run folder)."""
    label = label or f"{out}"
    if _is_empty_dir(out):
        return
    why = foreign_content(out)
    old = (read_manifest(out) or {}).get("kind")
    if why is None and kind is not None and old != kind:
        why = f"is a gridwalk {old} folder, not a {kind} folder"
    if why is None:
        return
    if not force:
        raise UserError(f"{label}: not replaced: it {why}; choose another folder, move your files out, or "
                        "--force to replace it with everything in it")
    git = _git_inside(out)
    if git is not None:
        raise UserError(f"{label}: not replaced even with --force: it holds {git}")
    real = out.resolve()
    for f in inputs:
        if f is not None and _is_within(Path(f).resolve(), real):
            raise UserError(f"{label}: not replaced even with --force: it holds the input {f}")


# ----------------------------------------------------------------------------------------------------------
# Temporary folders and the atomic switch

def _lock(path: Path, blocking: bool = True) -> int | None:
    """An exclusive flock on a folder (its descriptor, to close to unlock), or None if another holds it."""
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _is_our_temp(p: Path) -> bool:
    if (p / _OLD_MARK).is_file():
        return True
    try:
        m = json.loads((p / MANIFEST).read_bytes())
    except (OSError, ValueError):
        return False
    return isinstance(m, dict) and m.get("tool") == TOOL


def clean_stale(parent: Path) -> list[Path]:
    """Remove the temporary folders of gridwalk runs that died in `parent` (not locked by a live process)."""
    removed = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for e in entries:
        if not _TEMP_RE.match(e.name) or not e.is_dir(follow_symlinks=False):
            continue
        p = Path(e.path)
        try:
            fd = _lock(p, blocking=False)
        except OSError:
            continue
        if fd is None:
            continue  # a live run owns it
        try:
            if _is_our_temp(p):
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
        finally:
            os.close(fd)
    return removed


def _lock_parent(parent: Path) -> int | None:
    """The lock of a parent folder for checking and switching its gridwalk folders; None when the parent is one
    of this process's own temporary folders (a batch's run folders: private, and already locked by us)."""
    st = os.stat(parent)
    return None if (st.st_dev, st.st_ino) in _HELD else _lock(parent)


def clean_stale_tree(folder: Path) -> None:
    """clean_stale in `folder` and every folder below it that holds a temporary folder's name (links not
    followed)."""
    found = [Path(d) for d, dirs, _ in os.walk(folder) if any(_TEMP_RE.match(n) for n in dirs)]
    for d in found:
        clean_stale(d)


def _temp_sibling(out: Path, kind: str) -> tuple[Path, int]:
    """A new locked, empty folder `.NAME.<kind>-<hex>` beside `out`."""
    for _ in range(100):
        p = out.parent / f".{out.name}.{kind}-{secrets.token_hex(8)}"
        try:
            os.mkdir(p, 0o700)
        except FileExistsError:
            continue
        return p, _lock(p)
    raise UserError(f"cannot make a temporary folder beside {out}")


def _register_part(parent: Path, name: str) -> None:
    """A new part `name` of a parent folder that has a gridwalk manifest (no manifest: nothing to record)."""
    m = read_manifest(parent)
    if m is None:
        return
    if name not in m["parts"]:
        m["parts"] = sorted([*m["parts"], name])
        m["files"].pop(name, None)
        m["folders"] = [f for f in m["folders"] if f != name and not f.startswith(name + "/")]
        m["files"] = {k: v for k, v in m["files"].items() if not k.startswith(name + "/")}
        _write_json_atomic(parent / MANIFEST, m)


def _default_kind(out: Path) -> str:
    """A subfolder of a gridwalk folder is of the kind its name says (report, twin, ...); else a run folder."""
    return out.name if read_manifest(out.parent) is not None else "run"


@contextmanager
def atomic_dir(out: str | Path, *, kind: str | None = None, force: bool = False, inputs=()):
    """Yields an empty private folder; on success it becomes `out` with a manifest (replacing an old `out`
    only as the module's rules allow), on any error or signal it vanishes and `out` is left as it was.

    `out` may be a subfolder of another gridwalk folder (RUN_DIR / "firmware"): the parent's manifest then
    records it as a part. A symbolic link is never followed: neither `out` nor a link inside it."""
    out = Path(os.path.abspath(out))
    label = str(out)
    kind = kind or _default_kind(out)
    check_out_dir(out, force=force, inputs=inputs, label=label, kind=kind)
    out.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(out.parent)
    tmp, tmp_fd = _temp_sibling(out, "tmp")
    st = os.fstat(tmp_fd)
    _HELD.add((st.st_dev, st.st_ino))
    try:
        # The marker that makes a killed run's folder recognisable as gridwalk's own temporary folder.
        (tmp / MANIFEST).write_text(json.dumps({"tool": TOOL, "complete": False, "pid": os.getpid()}) + "\n")
        yield tmp
        _write_json_atomic(tmp / MANIFEST, build_manifest(tmp, kind))
        os.chmod(tmp, 0o755)
        parent_fd = _lock_parent(out.parent)  # one switch at a time in a parent (concurrent runs to one out)
        try:
            _switch(tmp, out, force, inputs, label, kind)
            _register_part(out.parent, out.name)
        finally:
            if parent_fd is not None:
                os.close(parent_fd)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        _HELD.discard((st.st_dev, st.st_ino))
        os.close(tmp_fd)


def _switch(tmp: Path, out: Path, force: bool, inputs, label: str, kind: str) -> None:
    if not os.path.lexists(out):
        try:
            os.rename(tmp, out)
        except OSError as e:
            if e.errno in (errno.ENOTEMPTY, errno.EEXIST):
                raise UserError(f"{label}: another program created it meanwhile; nothing replaced") from None
            raise
        return
    # Checked again under the lock: the folder may have changed while we worked.
    check_out_dir(out, force=force, inputs=inputs, label=label, kind=kind, _locked=True)
    holder, holder_fd = _temp_sibling(out, "old")
    try:
        try:
            (holder / _OLD_MARK).write_text("a folder gridwalk replaced; safe to delete\n")
            os.rename(out, holder / "old")
        except BaseException:
            shutil.rmtree(holder, ignore_errors=True)
            raise
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(holder / "old", out)  # the old folder goes back
            shutil.rmtree(holder, ignore_errors=True)
            raise
    finally:
        os.close(holder_fd)
    shutil.rmtree(holder, ignore_errors=True)


def read_run_plan(run_dir: str | Path, need=("motion",)) -> tuple[Path, dict]:
    """(run folder, its plan.json as a dict), read within bounds, with the keys in `need` present: the one reader
    of a run folder's plan for the commands that take RUN_DIR (twin, stream, report)."""
    from gridwalk.files import read_json

    run = Path(run_dir)
    if not run.is_dir():
        raise UserError(f"run folder {run_dir}: not a folder")
    pj = run / "plan.json"
    if not pj.is_file():
        raise UserError(f"run folder {run_dir}: no plan.json (make one with `gridwalk run ... --out {run_dir}`)")
    plan = read_json(pj, f"plan {pj}")
    if not isinstance(plan, dict):
        raise UserError(f"plan {pj}: not a gridwalk plan (a JSON {type(plan).__name__}, not an object)")
    missing = [k for k in need if k not in plan]
    if missing:
        raise UserError(f"plan {pj}: not a gridwalk plan (no {', '.join(map(repr, missing))})")
    return run, plan
