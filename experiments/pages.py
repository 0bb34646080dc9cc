"""Build the experiment pages from experiments/results/ (standard library only, no JAX).

experiments/README.md is the hand-written snippets of experiments/pages/ (in file-name order) with
their directives expanded into the result files' figures, commands and tables; README.md's
headline table, between its ``results:begin`` / ``results:end`` markers, comes from the
``learned.json`` result files. ``python experiments/pages.py`` writes both; ``--check`` only says
whether they are up to date (exit status 1 if not).

A directive is a line of its own in a snippet:
  {{results FIGURE [DATASET ...]}}  each data set's FIGURE.png, command and FIGURE.md table
  {{link FIGURE [DATASET ...]}}     the same, with a link to the table instead of the table
"""

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results"
SNIPPETS = ROOT / "experiments" / "pages"
PAGE = ROOT / "experiments" / "README.md"
README = ROOT / "README.md"

ORDER = ("apc2016-mit-binB", "apc2016-mit-pencilcup", "synthetic", "benchmark")
BEGIN = "<!-- results:begin (made by python experiments/pages.py from experiments/results) -->"
END = "<!-- results:end -->"
HEADER = re.compile(r"<!-- (?P<command>.*) ; (?P<seconds>[\d.]+) s ; commit (?P<commit>\S+) -->")
DIRECTIVE = re.compile(r"\{\{(results|link) (\S+)((?: \S+)*)\}\}")
MODELS = ("hand-tuned", "learned", "learned, colour sigmas frozen")


def datasets(results=RESULTS):
    """The result folders: the known ones in ORDER, then any others by name."""
    names = sorted(p.name for p in results.iterdir() if p.is_dir())
    return [n for n in ORDER if n in names] + [n for n in names if n not in ORDER]


def read_result(path):
    """A result table's (command, seconds, commit, body); the first line is its header comment."""
    first, _, body = path.read_text().partition("\n")
    match = HEADER.fullmatch(first.strip())
    if match is None:
        raise ValueError(f"{path}: the first line is not a result header comment")
    return match["command"], match["seconds"], match["commit"], body.strip()


def figure_block(figure, dataset, with_table, results=RESULTS):
    """One data set's part of a section: its figure, the command that made it and its table."""
    folder = results / dataset
    command, seconds, commit, body = read_result(folder / f"{figure}.md")
    lines = [f"**{dataset}**", ""]
    if (folder / f"{figure}.png").exists():
        lines += [f"![{figure} {dataset}](results/{dataset}/{figure}.png)", ""]
    lines += ["```bash", command, "```", "", f"({seconds} s, commit {commit})", ""]
    if with_table:
        lines += ["<details><summary>tables</summary>", "", body, "", "</details>", ""]
    else:
        lines += [f"Tables: [results/{dataset}/{figure}.md](results/{dataset}/{figure}.md).", ""]
    return lines


def expand(snippet, used, results=RESULTS):
    """A snippet's text with its directives expanded; the result files it shows go into used."""
    out = []
    for line in snippet.splitlines():
        match = DIRECTIVE.fullmatch(line.strip())
        if match is None:
            out.append(line)
            continue
        kind, figure, names = match[1], match[2], match[3].split()
        shown = [d for d in (names or datasets(results)) if (results / d / f"{figure}.md").exists()]
        if not shown:
            raise ValueError(f"{line.strip()}: no result file {figure}.md")
        for dataset in shown:
            out += figure_block(figure, dataset, kind == "results", results)
            used.add(f"{dataset}/{figure}.md")
    text = "\n".join(out).strip()
    return re.sub(r"\n{3,}", "\n\n", text) + "\n"


def build_page(snippets=SNIPPETS, results=RESULTS):
    """The text of experiments/README.md."""
    used = set()
    parts = [expand(p.read_text(), used, results) for p in sorted(snippets.glob("*.md"))]
    rest = sorted(f"{d}/{p.name}" for d in datasets(results) for p in (results / d).glob("*.md"))
    rest = [name for name in rest if name not in used]
    if rest:
        links = [f"- [{name}](results/{name})" for name in rest]
        parts.append("\n".join(["## Other result tables", "", *links]) + "\n")
    note = "<!-- made by python experiments/pages.py: edit experiments/pages/, not this file -->\n"
    return note + "\n".join(parts)


def cell(scores):
    return f"{scores['precision']:.3f} / {scores['recall']:.3f} / **{scores['f05']:.3f}**"


def headline(results=RESULTS):
    """README's table: each learned.json's test sets, hand-tuned vs learned, P / R / F0.5."""
    rows = [
        "| test set (pairs) | hand-tuned | learned | learned, colour sigmas frozen |",
        "|---|---|---|---|",
    ]
    for dataset in datasets(results):
        path = results / dataset / "learned.json"
        if not path.exists():
            continue
        record = json.loads(path.read_text())
        for test, by_model in record["results"].items():
            pairs = by_model[MODELS[0]]["pairs"]
            cells = [cell(by_model[m]) if m in by_model else "-" for m in MODELS]
            rows.append(f"| {test} ({pairs}) | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def build_readme(text, results=RESULTS):
    """README.md's text with the block between the markers made anew."""
    head, sep, rest = text.partition(BEGIN)
    _, sep2, tail = rest.partition(END)
    if not sep or not sep2:
        raise ValueError("README.md lacks the results:begin / results:end markers")
    return f"{head}{BEGIN}\n{headline(results)}\n{END}{tail}"


def main(argv=None):
    parser = argparse.ArgumentParser(description="Build the experiment pages from the results.")
    parser.add_argument("--check", action="store_true", help="only check that they are current")
    args = parser.parse_args(argv)
    wanted = {PAGE: build_page(), README: build_readme(README.read_text())}
    stale = [path for path, text in wanted.items() if path.read_text() != text]
    if args.check:
        for path in stale:
            print(f"{path.relative_to(ROOT)} is out of date: run python experiments/pages.py")
        return 1 if stale else 0
    for path in stale:
        path.write_text(wanted[path])
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
