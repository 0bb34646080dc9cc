"""The docs: generated pages are current, the README is short and opens with its commands, and
every relative link points to a file (and heading) that exists."""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = [
    "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && jaxseg demo",
    'pip install -e ".[test]" && python -m pytest',
]
PAGES = [
    ROOT / "README.md",
    ROOT / "experiments" / "README.md",
    *sorted((ROOT / "docs").glob("*.md")),
]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def load_pages_script():
    sys.path.insert(0, str(ROOT / "experiments"))  # its sections module lies beside it
    path = ROOT / "experiments" / "results_page.py"
    spec = importlib.util.spec_from_file_location("results_page", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def slug(heading):
    """GitHub's anchor for a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path):
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return {slug(m[1]) for m in re.finditer(r"^#+ (.+)$", text, flags=re.M)}


def test_results_page_and_readme_block_are_generated_from_the_results():
    pages = load_pages_script()
    page = ROOT / "docs" / "results.md"
    assert page.read_text() == pages.build_page(), "run python experiments/results_page.py"
    readme = (ROOT / "README.md").read_text()
    assert readme == pages.build_readme(readme), "run python experiments/results_page.py"


def test_experiments_readme_is_an_index_of_every_script():
    text = (ROOT / "experiments" / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    scripts = sorted(p.name for p in (ROOT / "experiments").glob("*.py"))
    missing = [name for name in scripts + ["run_all.sh"] if f"`{name}`" not in text]
    assert not missing, f"experiments/README.md does not list {missing}"


def test_readme_is_short_and_opens_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    first_block = lines.index("```bash")
    assert all(not line.strip() or line.startswith("#") for line in lines[:first_block])
    assert lines[first_block + 1 : first_block + 3] == COMMANDS
    assert lines[first_block + 3] == "```"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_to_files_that_exist(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    broken = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):
            continue
        file, _, anchor = target.partition("#")
        path = (page.parent / file).resolve() if file else page
        if not path.exists():
            broken.append(target)
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(target)
    assert not broken, f"{page.name}: broken links {broken}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_examples_compile_and_no_spec_citations(page):
    text = page.read_text()
    for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        compile(block, str(page), "exec")
    assert "SPEC section" not in text and "SPEC.md" not in text
