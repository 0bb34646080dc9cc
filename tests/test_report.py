"""The HTML report (jaxseg.viz.report): its tables and numbers, self-contained, the confusion
matrix's counts, evaluate --report, and the page as a real headless browser draws it."""

import base64
import hashlib
import html
import re
import shlex
import shutil
import subprocess
from html.parser import HTMLParser

import cv2
import numpy as np
import pytest

import jaxseg
from jaxseg.cli import main
from jaxseg.io import write_generic_dataset
from jaxseg.viz.report import FrameViews, build_report, confusion_counts

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


class Page(HTMLParser):
    """Rows per table class, the images' sources and every link-like attribute of a page."""

    def __init__(self, text):
        super().__init__()
        self.rows, self.images, self.links, self._table = {}, [], [], None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = attrs.get("class", "")
            self.rows.setdefault(self._table, 0)
        elif tag == "tr" and self._table is not None:
            self.rows[self._table] += 1
        elif tag == "img":
            self.images.append(attrs["src"])
        self.links += [attrs[key] for key in ("href", "src") if key in attrs]


@pytest.fixture(scope="module")
def evaluated(synthetic_model, synthetic_prepared):
    test = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:], features=synthetic_prepared.features[6:]
    )
    evaluation = jaxseg.evaluate(synthetic_model, test)
    views = FrameViews(synthetic_model.objects)
    views.add(test, evaluation.results)
    return evaluation, views


@pytest.fixture(scope="module")
def report(evaluated, tmp_path_factory):
    evaluation, views = evaluated
    text = build_report(evaluation, views, summary={"data set": "synthetic <demo>"})
    path = tmp_path_factory.mktemp("report") / "report.html"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_the_report_holds_every_table_and_inlines_its_pictures(evaluated, report):
    evaluation, views = evaluated
    text = report.read_text()
    page = Page(text)
    objects = len(evaluation.per_object)
    assert page.rows["objects"] == objects + 1  # the header and one row per object
    labels = {truth for truth, _ in views.confusion}
    assert "shelf" in labels and page.rows["confusion"] == len(labels) + 1
    assert page.rows["pairs"] == len(evaluation.per_frame) + len(evaluation.pairs)
    assert len(page.images) == len(evaluation.per_frame)
    assert all(src.startswith("data:image/jpeg;base64,") for src in page.images)
    assert all(link.startswith("data:") for link in page.links)  # nothing fetched
    jpeg = base64.b64decode(page.images[0].split(",", 1)[1])
    assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape[1] <= 1000
    assert "synthetic &lt;demo&gt;" in text  # text from outside is escaped
    assert f"{evaluation.summary.f05:.3f}" in text and f"{evaluation.coco.ap:.3f}" in text
    worst = min(evaluation.per_frame, key=lambda name: evaluation.per_frame[name].f05)
    frames = re.findall(r"<h3>([^:]+):", text)
    assert frames[0] == worst and len(frames) == len(evaluation.per_frame)


def test_confusion_counts_where_the_true_pixels_went():
    shape = (10, 10)
    a, b = np.zeros(shape, bool), np.zeros(shape, bool)
    a[:5], b[:, :5] = True, True
    segments = {"shelf": ~a, "a": a}
    counts = confusion_counts(segments, {"a": b}, np.ones(shape, bool))
    assert counts == {
        ("a", "a"): 25,
        ("a", "shelf"): 25,
        ("shelf", "a"): 25,
        ("shelf", "shelf"): 25,
    }
    both = confusion_counts({**segments, "c": b}, {"a": b}, np.ones(shape, bool))
    assert both[("a", "several segments")] == 25 and both[("a", "c")] == 25  # rows add up
    within = np.zeros(shape, bool)
    within[:2] = True
    assert sum(confusion_counts(segments, {"a": b}, within).values()) == 20


@pytest.mark.slow
def test_the_report_rows_add_up_to_the_true_pixels(evaluated):
    evaluation, views = evaluated
    for name in evaluation.per_object:
        true_pixels = sum(pair.true for pair in evaluation.pairs if pair.target == name)
        row = sum(count for (truth, _), count in views.confusion.items() if truth == name)
        assert row == true_pixels  # the synthetic objects lie inside the bin
        overlap = sum(pair.overlap for pair in evaluation.pairs if pair.target == name)
        alone, shared = views.confusion[name, name], views.confusion[name, "several segments"]
        assert alone <= overlap <= alone + shared  # its true pixels in its segment alone, or not


@pytest.mark.slow
def test_evaluate_writes_the_report(tmp_path, capsys, synthetic_frames, synthetic_model):
    data = write_generic_dataset(synthetic_frames[6:8], tmp_path / "data")
    model = tmp_path / "model.json"
    jaxseg.save_model(synthetic_model, model)
    report = tmp_path / "report.html"
    evaluate = ["-q", "evaluate", str(model), str(data), "--report", str(report)]
    assert main([*evaluate, "--seed", "3"]) == 0
    assert f"report -> {report}" in capsys.readouterr().out
    text = report.read_text()
    assert Page(text).rows["objects"] >= 2
    summary = dict(re.findall(r"<tr><th>([^<]+)</th><td>(.*?)</td></tr>", text))
    assert summary["command"] == html.escape(shlex.join(["jaxseg", *evaluate, "--seed", "3"]))
    assert summary["jaxseg"] == jaxseg.__version__
    sha = hashlib.sha256(model.read_bytes()).hexdigest()
    assert summary["model"] == html.escape(f"{model} (SHA-256 {sha[:16]}...)")
    made = "; ".join(f"{key}: {value}" for key, value in synthetic_model.info.items())
    assert summary["model made with"] == html.escape(made or "not recorded")
    assert summary["data set"] == html.escape(str(data)) and summary["frames"] == "all"
    assert "seed=3" in summary["settings"] and "labelling=" in summary["settings"]
    assert main(evaluate) == 2  # not over an existing file without --force
    assert main([*evaluate, "--force"]) == 0


def _browser():
    return next((path for name in BROWSERS if (path := shutil.which(name))), None)


@pytest.mark.slow
def test_a_headless_browser_draws_the_report(report, tmp_path):
    browser = _browser()
    if browser is None:
        pytest.skip("no Chromium installed (apt-get install chromium)")
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
    ]
    shot = tmp_path / "shot.png"
    url = report.resolve().as_uri()
    run = [browser, *flags, f"--screenshot={shot}", "--window-size=1200,2000", url]
    subprocess.run(run, capture_output=True, timeout=120, check=True)
    picture = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert picture is not None and picture.shape[:2] == (2000, 1200)
    assert (picture < 250).any(axis=2).mean() > 0.05  # not blank: text, tables, pictures
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 1000  # the overlays are drawn
    dom = subprocess.run(
        [browser, *flags, "--dump-dom", url], capture_output=True, timeout=120, check=True
    ).stdout.decode()
    rendered = Page(dom)
    assert rendered.rows == Page(report.read_text()).rows


def _luminance(rgb):
    """WCAG relative luminance of an sRGB colour."""
    channels = np.asarray(rgb, float) / 255
    linear = np.where(channels <= 0.04045, channels / 12.92, ((channels + 0.055) / 1.055) ** 2.4)
    return float(linear @ [0.2126, 0.7152, 0.0722])


@pytest.mark.parametrize("tint", [(255, 250, 200), (0, 0, 128), (128, 128, 128)])
def test_overlay_labels_are_large_on_a_high_contrast_box(tint):
    from jaxseg.viz.overlay import LABEL_BOX, LABEL_TEXT, overlay_image

    color = np.full((480, 640, 3), tint, np.uint8)
    mask = np.zeros((480, 640), bool)
    mask[200:300, 250:400] = True
    picture = overlay_image(color, {"shelf": ~mask, "duck": mask}, colors={"duck": tint})
    box = np.all(picture == LABEL_BOX, axis=-1)
    rows, columns = np.nonzero(box)
    assert rows.size and 200 <= rows.min() and rows.max() < 300  # over the segment
    height = rows.max() - rows.min() + 1
    assert height >= 22  # letters about 15 px high at 480 rows (the paper's frames)
    inside = picture[rows.min() : rows.max() + 1, columns.min() : columns.max() + 1]
    text = np.all(inside == LABEL_TEXT, axis=-1)
    assert text.sum() >= 60  # the name's strokes, in white
    lighter, darker = sorted([_luminance(LABEL_TEXT), _luminance(LABEL_BOX)], reverse=True)
    assert (lighter + 0.05) / (darker + 0.05) >= 7  # WCAG AAA for text
