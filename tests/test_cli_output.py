"""Where the commands write (jaxseg.cli.output): never into a user's folder without --force, never
where the source data set is, no litter after a failed run; resume only in jaxseg's folders."""

import json
import shutil

import pytest

from jaxseg.cli import main
from jaxseg.cli.output import OUTPUT_MARKER, check_dataset_folder, output_folder, prepare_output_dir
from jaxseg.errors import JaxsegError

from .conftest import FEW_CANDIDATES


def _files(folder):
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


def test_a_foreign_output_folder_is_not_written_into(tmp_path, capsys):
    out = tmp_path / "photos"
    out.mkdir()
    (out / "holiday.png").write_text("keep")
    assert main(["-q", "demo", "-o", str(out), "--frames", "12"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["holiday.png"]


def test_writing_into_an_earlier_output_folder_needs_force_and_says_what_stays(tmp_path, capsys):

    out = tmp_path / "segments"
    prepare_output_dir(out, force=False, command="segment")
    assert capsys.readouterr().err == ""
    (out / "frame-7").mkdir()  # an earlier run's frame
    with pytest.raises(JaxsegError, match="holds an earlier segment run: --resume finishes it"):
        prepare_output_dir(out, force=False, command="segment")
    with pytest.raises(JaxsegError, match="holds the output of jaxseg segment; pass --force"):
        prepare_output_dir(out, force=False, command="show")
    prepare_output_dir(out, force=False, resuming=True, command="segment")  # its own, resumed
    prepare_output_dir(out, force=True, command="segment")
    assert "holds earlier output (1 entry)" in capsys.readouterr().err
    assert (out / "frame-7").is_dir()
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    with pytest.raises(JaxsegError, match="is not empty; pass --force"):
        prepare_output_dir(photos, force=False, resuming=True, command="segment")
    prepare_output_dir(photos, force=True)
    assert "holds files jaxseg did not write (1 entry)" in capsys.readouterr().err
    assert (photos / "holiday.png").read_text() == "keep"


def test_a_run_that_fails_takes_away_only_the_empty_folder_it_made(tmp_path):

    def fail_in(path, write=False, force=False):
        with pytest.raises(KeyboardInterrupt), output_folder(path, force=force):
            if write:
                (path / "frame-0").mkdir()
            raise KeyboardInterrupt

    fail_in(tmp_path / "new")
    assert not (tmp_path / "new").exists()
    fail_in(tmp_path / "partial", write=True)
    assert (tmp_path / "partial" / "frame-0").is_dir()  # what a run wrote stays
    (tmp_path / "mine").mkdir()
    fail_in(tmp_path / "mine")
    assert list((tmp_path / "mine").iterdir()) == []  # the user's folder stays, as it was
    fail_in(tmp_path / "partial", force=True)
    assert (tmp_path / "partial" / OUTPUT_MARKER).is_file()  # an earlier run's output stays


def test_a_killed_writes_leftovers_are_named(tmp_path, capsys):

    check_dataset_folder(tmp_path / "bench", force=False)
    assert capsys.readouterr().err == ""
    (tmp_path / ".bench.partial-x1y2").mkdir()  # what a killed write leaves
    check_dataset_folder(tmp_path / "bench", force=False)
    err = capsys.readouterr().err
    assert f"note: {tmp_path / '.bench.partial-x1y2'} beside bench: left by an earlier" in err


def test_convert_never_writes_over_its_source(tmp_path, capsys, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    source = write_generic_dataset(synthetic_frames[:1], tmp_path / "source")
    before = _files(tmp_path)
    for dest, where in [
        (source, "is the source data set"),
        (source / "frames", "is inside the source data set"),
        (tmp_path, "holds the source data set"),
    ]:
        assert main(["-q", "convert", str(source), str(dest), "--force"]) == 2
        error = capsys.readouterr().err
        assert (
            error.startswith(f"jaxseg: error: {dest.resolve()} {where}") and error.count("\n") == 1
        )
    assert _files(tmp_path) == before
    # a folder of other files without --force: the CLI's words, not the Python API's
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    assert main(["-q", "convert", str(source), str(photos)]) == 2
    error = capsys.readouterr().err
    assert "not empty; pass --force to replace it" in error and "overwrite" not in error
    assert main(["-q", "convert", str(source), str(tmp_path / "source")]) == 2
    error = capsys.readouterr().err
    assert "is the source data set" in error
    assert _files(photos) == ["holiday.png"]


def test_benchmark_refuses_a_folder_of_other_files_in_cli_words(tmp_path, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    arguments = ["-q", "benchmark", "-o", str(photos), "--frames-per-split", "25,1,1"]
    assert main([*arguments, "--size", "80x60"]) == 2  # before any rendering
    error = capsys.readouterr().err
    assert "not empty; pass --force to replace it" in error and "overwrite" not in error
    assert _files(photos) == ["holiday.png"]


@pytest.mark.slow
def test_outputs_never_go_where_the_data_is_nor_where_a_folder_or_file_is_in_the_way(
    tmp_path, capsys, monkeypatch, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    before = _files(tmp_path)
    segment = ["-q", "segment", str(model), str(data), "--force", "-o"]
    for output, message in [
        (data / "frames", "is inside the source data set"),  # --force would replace its masks
        (tmp_path, "holds the source data set"),
    ]:
        assert main([*segment, str(output)]) == 2
        assert f"{output.resolve()} {message}" in capsys.readouterr().err
    assert main(["-q", "show", str(data), "-o", str(data), "--force"]) == 2
    assert "is the source data set" in capsys.readouterr().err
    monkeypatch.setenv("JAXSEG_DATA", str(tmp_path))
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")  # "-o one" here does not make "one" mean ./one
    assert main(["-q", "show", "one", "-o", "one"]) == 0
    assert (tmp_path / "work" / "one" / f"{synthetic_frames[0].name}.png").is_file()
    shutil.rmtree(tmp_path / "work")
    assert main(["-q", "fit", str(data), "-o", str(tmp_path), "--force"]) == 2
    assert f"{tmp_path} is a folder; give a file name" in capsys.readouterr().err
    assert (
        main(["-q", "fit", str(data), "-o", str(tmp_path / "m.json"), "--features", "color,color"])
        == 2
    )
    assert "names a feature twice" in capsys.readouterr().err
    assert main(["-q", "info", str(model), "--tables", str(tmp_path / "tables.jpg")]) == 2
    assert "give a name ending in .png" in capsys.readouterr().err
    assert _files(tmp_path) == before
    name = synthetic_frames[0].name
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("mine")  # where the frame's masks go
    assert main([*segment, str(out)]) == 2
    assert f"{name} is a file, where the masks of frame {name} go" in capsys.readouterr().err
    assert (out / name).read_text() == "mine"
    assert sorted(path.name for path in out.iterdir()) == [".jaxseg-output", name]  # up front


@pytest.mark.slow
def test_a_frame_segmented_again_holds_only_its_own_files(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    frames = [synthetic_frames[index] for index in FEW_CANDIDATES[:2]]
    data = write_generic_dataset(frames, tmp_path / "two")
    first, second = (tmp_path / "out" / frame.name for frame in frames)
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    run = ["-q", "segment", str(model), str(data), "-o", str(tmp_path / "out")]
    assert main([*run, "--extra-candidates", "1"]) == 0
    with_extras = {path.name for path in first.iterdir()}
    assert main([*run, "--resume"]) == 2  # other settings: refused, then with --force
    assert "was made by another run (different --extra-candidates)" in capsys.readouterr().err
    assert main([*run, "--resume", "--force"]) == 0  # both frames again, without extras
    fresh = tmp_path / "fresh"
    assert main(["-q", "segment", str(model), str(data), "-o", str(fresh)]) == 0
    assert (
        {path.name for path in first.iterdir()}
        == {path.name for path in (fresh / first.name).iterdir()}
        < with_extras
    )  # the extras' masks are gone
    forged = {"files": ["notes.png", "overlay.png"]}  # a record jaxseg did not write
    (second / "notes.png").write_text("keep")
    (second / "settings.json").write_text(json.dumps(forged))
    assert main([*run, "--resume", "--force"]) == 0  # no data named: --force to replace
    assert (second / "notes.png").read_text() == "keep"  # not a file of jaxseg's record
    (first / "overlay.png").unlink()  # a listed file deleted
    (second / "settings.json").write_text("[1]")  # a record that is not one
    capsys.readouterr()
    assert main([*run, "--resume"]) == 0
    assert "resuming: 0 of 2 frames" in capsys.readouterr().err
    assert (first / "overlay.png").is_file()
    copy = write_generic_dataset(frames, tmp_path / "copy")  # the same frame names
    run[3] = str(copy)
    assert main(run) == 2
    assert "holds an earlier segment run: --resume finishes it" in capsys.readouterr().err
    assert main([*run, "--resume"]) == 2
    assert f"{first} holds frame {first.name} of another data set ({data.resolve()})" in (
        capsys.readouterr().err
    )
    assert main([*run, "--force"]) == 0


@pytest.mark.slow
def test_a_wider_selection_resumes_the_frames_of_a_narrower_one(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    frames = [synthetic_frames[index] for index in FEW_CANDIDATES[:3]]
    data = write_generic_dataset(frames, tmp_path / "three")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    arguments = ["segment", str(model), str(data), "-o", str(tmp_path / "out"), "--frames"]
    assert main(["-q", *arguments, "0-1"]) == 0
    capsys.readouterr()
    assert main(["-q", *arguments, "0-2", "--resume"]) == 0
    printed = capsys.readouterr()
    assert "resuming: 2 of 3 frames are in" in printed.err and "other settings" not in printed.err
    assert "segmented 1 frame " in printed.out
    extras = ["2", "--resume", "--extra-candidates", "1"]
    assert main(["-q", *arguments, *extras]) == 2  # other settings
    assert main(["-q", *arguments, *extras, "--force"]) == 0
    assert "0 of 1 frames are in" in capsys.readouterr().err  # extras: other settings


def test_resume_does_not_open_a_folder_jaxseg_did_not_write(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    out = tmp_path / "photos"
    out.mkdir()
    (out / "holiday.png").write_text("keep")
    assert main(["-q", "segment", str(model), str(data), "-o", str(out), "--resume"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["holiday.png"]
