"""The command's parser (jaxseg.cli.parser): option types, where -q goes, the version, and that
help and argument errors come without importing JAX."""

import subprocess
import sys

import pytest

from jaxseg.cli import main
from jaxseg.cli.parser import build_parser


def test_quiet_goes_before_or_after_the_verb():
    parser = build_parser()
    assert parser.parse_args(["-q", "demo"]).quiet and parser.parse_args(["demo", "-q"]).quiet
    assert not parser.parse_args(["demo"]).quiet


@pytest.mark.parametrize(
    "option, value, wanted",
    [
        ("--forest-trees", "0", "from 1 to 10000"),
        ("--forest-leaf", "0", "from 1 to 1000000"),
        ("--seed", "-1", "from 0 to 4294967295"),
        ("--seed", "4294967296", "from 0 to 4294967295"),
    ],
)
def test_numbers_out_of_range_are_refused_when_parsing(tmp_path, capsys, option, value, wanted):
    out = tmp_path / "out"
    arguments = ["segment", "no-model.json", "no-data", "-o", str(out), "--posterior", "forest"]
    with pytest.raises(SystemExit) as stop:
        main([*arguments, option, value])
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert f"argument {option}: must be a whole number {wanted}, got {value}" in error
    assert not out.exists()


def test_version_is_the_installed_one_and_fitted_models_record_it(capsys, synthetic_prepared):
    from importlib.metadata import version

    import jaxseg

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"jaxseg {version('jaxseg')}\n"  # pyproject reads jaxseg's
    frames, features = synthetic_prepared.frames[:2], synthetic_prepared.features[:2]
    model = jaxseg.fit_model(frames, features, info={"data": "two"})
    assert model.info == {"jaxseg": jaxseg.__version__, "data": "two"}


HEAVY = ("jax", "numpy", "cv2", "tqdm")
IMPORTED = f"import sys; print(sorted(set(sys.modules) & {set(HEAVY)!r}))"


def test_the_parser_and_help_import_no_jax():
    build = "import jaxseg.cli.parser as p; p.build_parser().parse_args(['demo']); " + IMPORTED
    for code in (
        build,
        "import jaxseg; jaxseg.__version__; dir(jaxseg); " + IMPORTED,
        "import sys; from jaxseg.cli import main\ntry:\n    main(['--help'])\n"
        "except SystemExit:\n    pass\n" + IMPORTED,
        "import sys; from jaxseg.cli import main\ntry:\n    main(['fit'])\n"
        "except SystemExit:\n    pass\n" + IMPORTED,
    ):
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert result.stdout.splitlines()[-1] == "[]", (code, result.stdout, result.stderr)
