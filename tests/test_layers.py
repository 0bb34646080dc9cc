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


def test_readers_and_the_core_sit_below_the_stages():
    """io reads (no shelf fitting, no runs, no learning); the JAX core and the checks import
    no workflow, reader or front end."""
    rules = {
        "io": ("jaxseg.shelf", "jaxseg.runs", "jaxseg.learn", "jaxseg.cli", "jaxseg.pipeline"),
        "checks.py": ("jaxseg.io", "jaxseg.runs", "jaxseg.model", "jaxseg.pipeline"),
        "params.py": ("jaxseg.io", "jaxseg.runs", "jaxseg.model", "jaxseg.pipeline"),
        "tables.py": ("jaxseg.io", "jaxseg.runs", "jaxseg.model", "jaxseg.pipeline"),
        "posterior.py": ("jaxseg.io", "jaxseg.runs", "jaxseg.model", "jaxseg.pipeline"),
        "blur.py": ("jaxseg.io", "jaxseg.runs", "jaxseg.model", "jaxseg.pipeline"),
        "shelf": ("jaxseg.runs", "jaxseg.learn", "jaxseg.pipeline", "jaxseg.model"),
        "runs": ("jaxseg.learn",),
    }
    offenders = []
    for path in modules():
        top = path.relative_to(PACKAGE).parts[0]
        for name in imported(path):
            if any(name == bad or name.startswith(bad + ".") for bad in rules.get(top, ())):
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert offenders == []


def test_every_import_inside_the_package_names_something_that_exists():
    """Imports inside functions (the CLI's, to start without JAX) run only when a command
    does: check them all here, so a moved name is found without running every command."""
    import importlib

    missing = []
    for path in modules():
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
