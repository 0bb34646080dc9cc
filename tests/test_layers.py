"""The package's shape: small modules, layers that import only below, a CLI nothing imports."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "jaxseg"
MAX_LINES = 400


def modules():
    return sorted(PACKAGE.rglob("*.py"))


def imported(path: Path) -> list[str]:
    """The absolute module names ``path`` imports (relative imports resolved)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            names.append(module)
            names += [f"{module}.{alias.name}" for alias in node.names]
    return names


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_is_over_400_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES


@pytest.mark.slow
def test_nothing_imports_the_cli():
    outside = [
        p
        for p in modules()
        if "cli" not in p.relative_to(PACKAGE).parts and p.name != "__main__.py"  # front ends
    ]
    outside += sorted((ROOT / "experiments").glob("*.py"))
    offenders = [
        str(p.relative_to(ROOT))
        for p in outside
        if any(name == "jaxseg.cli" or name.startswith("jaxseg.cli.") for name in imported(p))
    ]
    assert offenders == []


@pytest.mark.slow
def test_no_import_runs_back_up_to_the_package_root():
    """Inside jaxseg, ``from jaxseg import X`` or ``from . import X`` of a name the root
    defines (``__version__``) would import the whole public API first."""
    offenders = []
    for path in modules():
        for name in imported(path):
            if name in ("jaxseg.__version__",) or (
                name.startswith("jaxseg.") and name.count(".") == 1 and name[7:][0].isupper()
            ):
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert offenders == []


LAYERS = (  # the package's top-level modules and subpackages, lowest first (architecture.md)
    ("errors", "version", "constants", "geometry", "headers"),
    ("checks",),
    ("console", "frame"),
    ("files", "features", "segments", "scores"),
    ("io", "core"),
    ("synthetic", "shelf", "model"),
    ("model_file", "viz", "pipeline"),
    ("parameter_sets", "variants"),
    ("runs",),
    ("learn", "distributed"),
    ("cli",),
    ("__main__",),
)


def _group(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def test_the_package_root_holds_only_the_layers_modules():
    """A new module or subpackage at the root takes its place in ``LAYERS`` (and in
    architecture.md's map) before it lands."""
    groups = {_group(path) for path in modules()} - {"__init__"}
    assert groups == {name for layer in LAYERS for name in layer}


def test_each_group_imports_only_groups_below_it():
    """Each top-level module or subpackage imports (at import or inside functions) only from
    itself and the groups of lower layers: the tree reads in pipeline order."""
    level = {name: depth for depth, layer in enumerate(LAYERS) for name in layer}
    offenders = []
    for path in modules():
        group = _group(path)
        if group == "__init__":
            continue
        for name in imported(path):
            other = name.split(".")[1] if name.startswith("jaxseg.") else None
            if other in level and other != group and level[other] >= level[group]:
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert offenders == []


@pytest.mark.slow
def test_every_import_inside_the_package_names_something_that_exists():
    """Imports inside functions (the CLI's, to start without JAX; the experiment scripts')
    run only when a command does: check them all here, the package's, the experiments' and
    the tests', so a moved name is found without running every command."""
    import importlib

    missing = []
    scripts = sorted([*(ROOT / "experiments").glob("*.py"), *(ROOT / "tests").glob("*.py")])
    for path in [*modules(), *scripts]:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            names = imported_from(path, node)
            if names is None:
                continue
            module_name, wanted = names
            module = importlib.import_module(module_name)
            for name in wanted:
                if (
                    not hasattr(module, name)
                    and importlib.util.find_spec(f"{module_name}.{name}") is None
                ):
                    missing.append(f"{path.relative_to(ROOT)}: {module_name}.{name}")
    assert missing == []


def imported_from(path: Path, node: ast.ImportFrom) -> tuple[str, list[str]] | None:
    """(module, names) of a ``from ... import`` of jaxseg's own, else None."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)[:-1]
    base = parts[: len(parts) - node.level + 1] if node.level else []
    module = ".".join([*base, *([node.module] if node.module else [])])
    if not (module == "jaxseg" or module.startswith("jaxseg.")):
        return None
    return module, [alias.name for alias in node.names]


def module_name(path: Path) -> str:
    """The dotted name of a module file (a package's ``__init__.py``: the package)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the jaxseg modules it imports, at import time or inside functions alike
    (``from P import m`` of a submodule ``m`` points to ``P.m``, of a name to ``P``)."""
    files = {module_name(path) for path in modules()}
    graph = {}
    for path in modules():
        name, targets = module_name(path), set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names if alias.name in files}
            elif isinstance(node, ast.ImportFrom):
                found = imported_from(path, node)
                if found is None or found[0] not in files:
                    continue
                module, wanted = found
                targets |= {f"{module}.{w}" if f"{module}.{w}" in files else module for w in wanted}
        graph[name] = targets - {name}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm, iterative):
    modules that import each other, directly or round a loop.

    >>> import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}})
    [['a', 'b', 'c']]
    """
    order, low, stack, held, cycles = {}, {}, [], set(), []
    for start in sorted(graph):
        if start in order:
            continue
        work = [(start, iter(sorted(graph[start])))]
        order[start] = low[start] = len(order)
        stack.append(start)
        held.add(start)
        while work:
            node, targets = work[-1]
            target = next(targets, None)
            if target is not None:
                if target not in order:
                    order[target] = low[target] = len(order)
                    stack.append(target)
                    held.add(target)
                    work.append((target, iter(sorted(graph.get(target, ())))))
                elif target in held:
                    low[node] = min(low[node], order[target])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == order[node]:
                group = []
                while True:
                    member = stack.pop()
                    held.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    cycles.append(sorted(group))
    return sorted(cycles)


def test_import_cycles_are_found():
    graph = {"x": {"y"}, "y": {"x", "z"}, "z": set(), "w": {"w2"}, "w2": {"z"}}
    assert import_cycles(graph) == [["x", "y"]]
    assert import_cycles({**graph, "z": {"w"}, "w2": {"y", "z"}}) == [["w", "w2", "x", "y", "z"]]


@pytest.mark.slow
def test_no_modules_import_each_other():
    """No import circle among jaxseg's modules, counting the imports inside functions (a
    command's on-demand imports): each module sits above everything it imports."""
    graph = import_graph()
    assert "jaxseg.runs.plan" in graph["jaxseg.runs"]  # the graph sees the package's imports
    assert "jaxseg.cli.commands" in graph["jaxseg.cli.runtime"]  # and imports in functions
    assert import_cycles(graph) == []


def test_the_public_names_are_listed_once_and_each_is_where_it_says():
    """``jaxseg.__all__`` holds exactly the names the package hands out (its lazy table and
    ``__version__``), each defined by the module the table names; a subpackage's ``__all__``
    is what its ``__init__`` imports."""
    import importlib

    import jaxseg

    homes = jaxseg._HOMES
    assert len(jaxseg.__all__) == len(set(jaxseg.__all__))
    assert set(jaxseg.__all__) == {*homes, "__version__"}
    assert set(jaxseg.__dir__()) >= set(jaxseg.__all__)
    for name, home in sorted(homes.items()):
        if home == "distributed" and importlib.util.find_spec("distributed") is None:
            continue  # the extra is not installed: its names still resolve where it is
        module = importlib.import_module(f"jaxseg.{home}")
        assert getattr(jaxseg, name) is getattr(module, name), name
    for path in sorted(PACKAGE.rglob("__init__.py")):
        tree = ast.parse(path.read_text())
        if path.parent == PACKAGE or not any(_assigns(node, "__all__") for node in tree.body):
            continue
        package = importlib.import_module(module_name(path))
        imported_here = {
            alias.asname or alias.name
            for node in tree.body
            if isinstance(node, ast.ImportFrom)
            for alias in node.names
            if not (alias.asname or alias.name).startswith("_")
        }
        assert imported_here <= set(package.__all__), path
        assert all(hasattr(package, name) for name in package.__all__), path


def _assigns(node: ast.stmt, name: str) -> bool:
    return isinstance(node, ast.Assign) and any(
        isinstance(target, ast.Name) and target.id == name for target in node.targets
    )
