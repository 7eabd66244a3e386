"""The import map: every arrow between rooms runs down a floor, and no module waits on itself.

A room is a top-level module (``bellkit/seeding.py``) or a package (``bellkit/planning``). The floors
are the ones ``docs/architecture.md`` draws. Imports under ``if TYPE_CHECKING:`` are not arrows
(they never run). The deliberate facades are allowed their upward imports, inside functions only:
``bellkit/__init__.py`` (``bk.value_iteration``) and ``FiniteMDP``'s methods that hand over to the
modules beside it (``FiniteMDP.save`` is ``mdp.io``'s, ``FiniteMDP.from_function`` ``mdp.builders``'),
and ``Transitions.to_minari``/``from_minari``, which are ``estimation.offline``'s.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: Lowest first. A room may import only rooms on lower floors.
FLOORS: list[set[str]] = [
    {"_types", "_version", "_extras", "_cache", "_interrupt", "_moved"},
    {
        "seeding",
        "choice",
        "specs",
        "_files",
        "_memory",
        "_progress",
        "_ray",
        "_json",
        "gym_make",
        "_gym_registration",
    },
    {"stats"},
    {"_display"},
    {"mdp"},
    {"planning", "bandits", "deep"},
    {"tabular", "pomdp"},
    {"exploration"},
    {"estimation"},
    {"ope"},
    {"plot", "experiments", "tour", "view"},
    {"cli"},
    {"__main__", "__init__"},
]

#: Modules whose function-level imports may run back up (see the module docstring).
FACADES = {"bellkit", "bellkit.mdp.model", "bellkit.estimation.transitions"}
# The old paths of moved modules (``bellkit.bandits.ope``, ``bellkit.estimation.ope``) forward to
# their new homes by name through ``bellkit._moved`` (an import by string, made when a name is
# used), for one release; they import nothing of their own.


def _modules() -> dict[str, Path]:
    out = {}
    for path in (SRC / "bellkit").rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def _imports(mods: dict[str, Path]) -> dict[str, set[tuple[str, bool]]]:
    """``module -> {(imported bellkit module, imported at module level)}``."""
    out: dict[str, set[tuple[str, bool]]] = defaultdict(set)
    for name, path in mods.items():
        tree = ast.parse(path.read_text())
        skip = _type_checking_lines(tree)
        top = {id(node) for node in tree.body}
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(tree):
            if not isinstance(node, ast.Import | ast.ImportFrom) or node.lineno in skip:
                continue
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = package[: len(package) - node.level + 1] if node.level else []
                mod = ".".join([*base, *([node.module] if node.module else [])])
                subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [mod, *subs]
            for target in targets:
                if target in mods and target != name:
                    out[name].add((target, id(node) in top))
    return out


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _floor(room: str) -> int:
    for i, floor in enumerate(FLOORS):
        if room in floor:
            return i
    raise AssertionError(f"room {room!r} is on no floor; add it to FLOORS and docs/architecture.md")


def test_every_arrow_between_rooms_runs_down():
    imports = _imports(_modules())
    up = []
    for module, targets in imports.items():
        for target, _ in targets:
            a, b = _room(module), _room(target)
            if a != b and _floor(a) <= _floor(b):
                up.append(f"{module} -> {target} (floor {_floor(a)} -> {_floor(b)})")
    assert not up, "imports that do not run down a floor:\n" + "\n".join(sorted(up))


def test_no_module_imports_itself_round_a_circle():
    """Modules, not rooms: Howard's loop once made policy_iteration and average_reward a circle."""
    imports = _imports(_modules())
    graph = {m: {t for t, top in targets if top or m not in FACADES} for m, targets in imports.items()}
    # a package's __init__ re-exports its modules: the package is a facade over them
    graph = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in graph.items()}
    cycles = _cycles(graph)
    assert not cycles, f"import circles: {cycles}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _drawn_floors() -> list[set[str]]:
    """The floors as ``docs/architecture.md`` draws them (``floor N  room room (a note) ...``)."""
    import re

    text = (SRC.parent / "docs" / "architecture.md").read_text()
    block = text.split("## The floors", 1)[1].split("```")[1]
    drawn: dict[int, set[str]] = {}
    for line in block.splitlines():
        match = re.match(r"floor (\d+)\s+(.*)", line.strip())
        if match:
            names = re.sub(r"\([^)]*\)", " ", match.group(2)).split()
            drawn[int(match.group(1))] = {"__init__" if n == "bellkit" else n for n in names}
    return [drawn[i] for i in sorted(drawn)]


def test_the_architecture_page_draws_these_floors():
    assert _drawn_floors() == FLOORS


def _rule_rows() -> list[tuple[str, str]]:
    """``(rule, where it lives)`` of every row of the page's "where each rule lives" table."""
    text = (SRC.parent / "docs" / "architecture.md").read_text()
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if (
            line.startswith("| ")
            and len(cells) == 3
            and cells[1].startswith("`")
            and not set(cells[0]) <= {"-"}
        ):
            rows.append((cells[0], cells[1]))
    return rows


def test_the_rule_table_names_only_modules_and_functions_that_exist():
    """Each module a row names exists, and each name in parentheses after it is defined in it."""
    import re

    rows = _rule_rows()
    assert len(rows) >= 40
    missing = []
    for rule, where in rows:
        # "`path.py` (`name`, `Class.method`, ...)" groups; a plain backticked name before them is free text
        for path, names in re.findall(r"`([\w/]+\.py)`(?: \(([^)]*)\))?", where):
            file = SRC / "bellkit" / path
            if not file.exists():
                missing.append(f"{rule}: {path} does not exist")
                continue
            source = file.read_text()
            for name in re.findall(r"`([A-Za-z_][\w.]*)`", names or ""):
                if name.endswith(".py") or name in ("numpy", "jax.numpy"):
                    continue  # a file or a library named in passing
                head = name.split(".")[0]
                defined = re.search(
                    rf"^\s*(def|class) {head}\b|^{head}\b\s*[:=]|^\s+def {name.split('.')[-1]}\b",
                    source,
                    re.M,
                )
                if not defined:
                    missing.append(f"{rule}: {path} has no {name}")
    assert not missing, "\n".join(missing)
