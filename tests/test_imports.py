"""The package's imports form no cycle: every import of src/gridwalk (at module level or inside a function),
read with the standard library's ast, points one way only."""
import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in (SRC / "gridwalk").rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The gridwalk modules `name` imports. `from pkg import x` is an import of pkg.x when that is a module,
    else of pkg; importing a submodule is not counted as importing its package's __init__ (Python runs that
    first, but an __init__ that re-exports its submodules is not a cycle)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add(sub if sub in mods else base)
    return {m for m in out if m in mods and m != name}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(n):
        state[n] = 1
        path.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_in_gridwalk():
    mods = _modules()
    graph = {n: _imports(n, p, mods) for n, p in mods.items()}
    assert "gridwalk.robot.profile" in graph and graph["gridwalk.cli"], "the walk found the package"
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_profile_is_a_plain_schema():
    """The robot profile imports nothing of the robot model, so any tool can read one."""
    mods = _modules()
    deps = _imports("gridwalk.robot.profile", mods["gridwalk.robot.profile"], mods)
    assert deps <= {"gridwalk.errors", "gridwalk.files", "gridwalk.robot.twin"}, deps
    # the [twin] table's schema is plain data too
    assert not _imports("gridwalk.robot.twin", mods["gridwalk.robot.twin"], mods)
