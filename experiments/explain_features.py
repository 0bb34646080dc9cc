"""Why fewer features can score better: measurements behind Fig. 8 (all six features against
colour and edge only).

    python experiments/explain_features.py --train apc2016-mit-binB:0-7 \\
        --test apc2016-mit-binB:8-14

For the first test set it measures:
- scores per object, out of sample (fit on --train) and in sample (fit on the test frames
  themselves): if the geometry features only failed to transfer from the training views to the
  test views, they would help in sample;
- where each target's predicted pixels lie (its own, the shelf's, other objects');
- each feature's evidence: the mean, over an object's pixels, of its log-likelihood minus the
  best other candidate's (the shelf included), on training and on test pixels; negative means
  the feature alone votes for something else;
- the objects' geometry on training and test pixels: depth coverage, height above the floor,
  the share of pixels within 15 mm of the shelf (where the shelf's dist2shelf peak is);
- how the protocol's F0.5 of mean precision and mean recall counts small, precise fragments
  (pairs with precision >= 0.9 and recall < 0.15), against the mean of the objects' F0.5;
- the max-smooth selection: how often the region it picks in the first labelling (the one
  holding the peak of the smoothed posterior) misses the object entirely, and the scores with the
  "largest" selection instead;
- an intervention: all six features with the four geometry features' likelihoods raised to a
  power ("trust") below 1, which weakens them without removing them.
"""

from __future__ import annotations

import dataclasses

import harness
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from jaxseg import FEATURES, SHELF, SegmentConfig, Segmenter, make_params
from jaxseg.core.tables import likelihood_tables
from jaxseg.model import training_masks
from jaxseg.segments.shapes import label_pixels, select_region

COLOUR_EDGE = ("color", "edge")
GEOMETRY = ("miss3d", "dist2shelf", "height3d", "height2d")
NEAR_SHELF_MM = 15
TRUSTS = (1.0, 0.5, 0.25, 0.1)


def log_tables(model) -> np.ndarray:
    is_shelf = jnp.asarray([name == SHELF for name in model.objects])
    counts = jnp.asarray(model.counts, jnp.float32)
    return np.asarray(likelihood_tables(model.params, counts, is_shelf))


def evidence(model, split) -> dict[str, dict[str, float]]:
    """Mean over each object's labelled pixels of log P(x_f | o) - max over o' != o of
    log P(x_f | o'), per feature (pixels where the feature has a value)."""
    tables = log_tables(model)
    rows = {name: index for index, name in enumerate(model.objects)}
    margins = {name: {f: [] for f in FEATURES} for name in model.objects}
    for frame, features in zip(split.prepared.frames, split.prepared.features):
        for name, mask in training_masks(frame, features).items():
            own = rows[name]
            others = [rows[o] for o in (SHELF, *frame.candidates) if o != name]
            for f, feature in enumerate(FEATURES):
                codes = features.codes[f][mask]
                codes = codes[codes >= 0]
                if codes.size and others:
                    best_other = tables[others][:, f][:, codes].max(axis=0)
                    margins[name][feature].append(tables[own, f, codes] - best_other)
    return {
        name: {f: float(np.mean(np.concatenate(v))) if v else float("nan") for f, v in row.items()}
        for name, row in margins.items()
    }


def geometry(split, names) -> dict[str, dict[str, float]]:
    """Depth coverage, height3d percentiles (mm) and the share of pixels near the shelf."""
    result = {}
    height, distance = FEATURES.index("height3d"), FEATURES.index("dist2shelf")
    for name in names:
        pixels, heights, near = 0, [], 0
        for frame, features in zip(split.prepared.frames, split.prepared.features):
            mask = training_masks(frame, features).get(name)
            if mask is None or not mask.any():
                continue
            codes = features.codes[height][mask]
            pixels += mask.sum()
            heights.append(codes[codes >= 0] * 2.0 - 100.0)
            dist = features.codes[distance][mask]
            near += np.count_nonzero((dist >= 0) & (dist <= NEAR_SHELF_MM))
        heights = np.concatenate(heights) if heights else np.zeros(0)
        p10, p50, p90 = np.percentile(heights, [10, 50, 90]) if heights.size else [np.nan] * 3
        result[name] = {
            "depth_coverage": float(heights.size / max(pixels, 1)),
            "height_p10_mm": float(p10),
            "height_median_mm": float(p50),
            "height_p90_mm": float(p90),
            "near_shelf_share_of_depth_pixels": float(near / max(heights.size, 1)),
        }
    return result


def confusion(split, evaluation) -> dict[str, dict[str, float]]:
    """Per target: the share of its predicted pixels (pooled over its pairs) on each true label."""
    shares = {}
    for frame, result in zip(split.prepared.frames, evaluation.results):
        predicted = result.full_masks()
        labelled = np.zeros(frame.shape, bool)
        for name in frame.masks:
            labelled |= frame.masks[name]
        for target, mask in predicted.items():
            if target == SHELF or not frame.masks.get(target, np.zeros(1, bool)).any():
                continue
            row = shares.setdefault(target, {"predicted": 0})
            row["predicted"] += int(mask.sum())
            for name, truth in frame.masks.items():
                row[name] = row.get(name, 0) + int((mask & truth).sum())
            row[SHELF] = row.get(SHELF, 0) + int((mask & ~labelled).sum())
    return {
        target: {k: v / max(row["predicted"], 1) for k, v in row.items() if k != "predicted"}
        for target, row in sorted(shares.items())
    }


def fragments(evaluation) -> dict:
    """Pairs the protocol scores as precise although they find little of the object."""
    pairs = evaluation.pairs
    precise = [p for p in pairs if p.precision >= 0.9 and p.recall < 0.15]
    f05 = [row.f05 for row in evaluation.per_object.values()]
    per_object = {name: sum(p.target == name for p in precise) for name in evaluation.per_object}
    return {
        "precise_fragments": len(precise),
        "precise_fragments_per_object": per_object,
        "pairs": len(pairs),
        "fragment_pixels_median": float(np.median([p.predicted for p in precise]))
        if precise
        else 0,
        "mean_of_object_f05": float(np.mean(f05)),
    }


def first_regions(model, split) -> dict[tuple[str, str], tuple[bool, float]]:
    """Per (frame, object): whether the max-smooth region of the first labelling (the one
    holding the peak of its smoothed posterior) misses the object entirely, and the share of
    the object's pixels that first labelling gives to it."""
    segmenter = Segmenter(model)
    frames, features = split.prepared.frames, split.prepared.features
    candidates = [frame.candidates for frame in frames]
    result = {}
    for index, _, smoothed in segmenter.posteriors(features, candidates):
        labels = label_pixels(list(smoothed), features[index].bin_mask)
        truth = training_masks(frames[index], features[index])
        for slot, name in enumerate(candidates[index], start=1):
            if name in truth and truth[name].any():
                region = select_region(labels == slot, smoothed[slot], "max_smooth")
                missed = not (region & truth[name]).any()
                result[frames[index].name, name] = (
                    missed,
                    float(np.mean(labels[truth[name]] == slot)),
                )
    return result


def peak_misses(model, split) -> dict[str, float]:
    """Per object: the share of its pairs whose first max-smooth region misses it."""
    first = first_regions(model, split)
    names = sorted({name for _, name in first})
    return {
        name: float(np.mean([m for (_, n), (m, _) in first.items() if n == name])) for name in names
    }


def worst_object_pairs(split, evaluations, model) -> dict:
    """Pair by pair, the object that loses most F0.5 with all six features against colour and
    edge: P and R of both, its depth coverage, how much of it the first labelling gives it and
    whether the first max-smooth region missed it, and where its final segment lies."""
    six, colour = evaluations["all six, out of sample"], evaluations["colour+edge, out of sample"]
    loss = {n: colour.per_object[n].f05 - six.per_object[n].f05 for n in six.per_object}
    worst = max(loss, key=loss.get)
    first = first_regions(model, split)
    miss3d = FEATURES.index("miss3d")
    rows = []
    by_frame = {f.name: (f, x) for f, x in zip(split.prepared.frames, split.prepared.features)}
    segments = {f.name: r.full_masks() for f, r in zip(split.prepared.frames, six.results)}
    colour_pairs = {(p.frame, p.target): p for p in colour.pairs}
    for pair in six.pairs:
        if pair.target != worst:
            continue
        frame, features = by_frame[pair.frame]
        mask = training_masks(frame, features)[worst]
        other = colour_pairs[pair.frame, pair.target]
        missed, labelled = first[pair.frame, worst]
        segment = segments[pair.frame][worst]
        elsewhere = {
            name: int((segment & truth).sum())
            for name, truth in frame.masks.items()
            if name != worst and (segment & truth).any()
        }
        rows.append(
            {
                "frame": pair.frame,
                "all six P": pair.precision,
                "all six R": pair.recall,
                "colour+edge P": other.precision,
                "colour+edge R": other.recall,
                "depth coverage": float(np.mean(features.codes[miss3d][mask] == 0)),
                "labelled as itself first (all six)": labelled,
                "first region missed (all six)": missed,
                "segment on other objects, px (all six)": ", ".join(
                    f"{name} {count}" for name, count in elsewhere.items()
                )
                or "-",
            }
        )
    return {"object": worst, "f05_loss": loss[worst], "pairs": rows}


def main(argv=None) -> None:
    args = harness.parse(harness.parser(__doc__, "explain_features"), argv)
    train, tests = harness.setup(args)
    test = tests[0]
    model = harness.fit(train)
    in_sample = harness.fit(test)
    sets = {"all six": FEATURES, "colour+edge": COLOUR_EDGE}
    runs, evaluations = {}, {}
    for fitted, label in ((model, "out of sample"), (in_sample, "in sample")):
        for set_name, features in sets.items():
            key = f"{set_name}, {label}"
            chosen = dataclasses.replace(fitted, features=features)
            evaluations[key] = harness.evaluate(chosen, test, args, description=key)
            runs[key] = {
                **harness.scores(evaluations[key]),
                "objects": harness.per_object(evaluations[key]),
            }
    largest = {}
    for set_name, features in sets.items():
        chosen = dataclasses.replace(model, features=features)
        evaluation = harness.evaluate(
            chosen, test, args, SegmentConfig(selection="largest"), description="largest"
        )
        largest[set_name] = {
            **harness.scores(evaluation),
            "objects": harness.per_object(evaluation),
            "peak_misses": peak_misses(chosen, test),
        }
    trust = {}
    for value in TRUSTS:
        params = make_params(trust=dict.fromkeys(GEOMETRY, value))
        evaluation = harness.evaluate(
            model.with_params(params), test, args, description=f"trust {value}"
        )
        trust[value] = {**harness.scores(evaluation), "objects": harness.per_object(evaluation)}
    names = list(runs["all six, out of sample"]["objects"])  # the test set's targets
    numbers = {
        "scores": runs,
        "fragments": {k: fragments(e) for k, e in evaluations.items() if "out" in k},
        "worst_object": worst_object_pairs(test, evaluations, model),
        "largest_selection": largest,
        "trust_of_geometry_features": trust,
        "confusion": {k: confusion(test, evaluations[k]) for k in evaluations if "out" in k},
        "evidence_train_pixels": evidence(model, train),
        "evidence_test_pixels": evidence(model, test),
        "geometry_train": geometry(train, names),
        "geometry_test": geometry(test, names),
    }

    ratios = (max(2.0, len(names) / 4), 1, 1)  # room for every object's bars
    fig, axes = plt.subplots(1, 3, figsize=(3.25 * sum(ratios), 3.6), width_ratios=ratios)
    series = {key: [runs[key]["objects"][n]["f05"] for n in names] for key in runs}
    harness.grouped_bars(axes[0], [harness.short(n) for n in names], series, ylabel="F0.5")
    axes[0].legend(fontsize=7, ncol=2, loc="upper left")
    axes[0].set_title(f"per object, {test.label}", fontsize=9)
    out = [k for k in runs if "out" in k]
    series = {
        "F0.5 (protocol)": [runs[k]["f05"] for k in out],
        "mean of objects' F0.5": [numbers["fragments"][k]["mean_of_object_f05"] for k in out],
        "F0.5, largest selection": [largest[k.split(",")[0]]["f05"] for k in out],
    }
    harness.grouped_bars(axes[1], [k.split(",")[0] for k in out], series, ylabel="")
    axes[1].tick_params(axis="x", rotation=0)
    axes[1].legend(fontsize=7, loc="upper left")
    axes[1].set_title("whole test set", fontsize=9)
    values = list(trust)
    axes[2].plot(values, [trust[v]["f05"] for v in values], "o-", label="all six, geometry^trust")
    reference = runs["colour+edge, out of sample"]["f05"]
    axes[2].axhline(reference, ls="--", c="gray", lw=1)
    axes[2].text(values[-1], reference + 0.01, "colour+edge", fontsize=7)
    axes[2].set_xscale("log")
    axes[2].set_xlabel("trust of the 4 geometry features", fontsize=8)
    axes[2].set_ylabel("F0.5")
    axes[2].set_ylim(0, 1)
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=7, loc="lower right")
    fig.suptitle("All six features against colour and edge only", fontsize=10)
    fig.tight_layout()

    lines = [f"train {args.train}, test {test.label}; in sample = fitted on the test frames", ""]
    lines.append(
        harness.table(
            ["features, fit", "P", "R", "F0.5", *(harness.short(n, 14) for n in names)],
            [
                [k, r["precision"], r["recall"], r["f05"], *(r["objects"][n]["f05"] for n in names)]
                for k, r in runs.items()
            ],
        )
    )
    lines += ["", "Precise fragments (P >= 0.9, R < 0.15) and the mean of the objects' F0.5:", ""]
    lines.append(
        harness.table(
            [
                "features",
                "precise fragments / pairs",
                "their median size (px)",
                "mean object F0.5",
                *(f"fragments {harness.short(n, 14)}" for n in names),
            ],
            [
                [
                    k,
                    f"{r['precise_fragments']} / {r['pairs']}",
                    f"{r['fragment_pixels_median']:.0f}",
                    r["mean_of_object_f05"],
                    *(r["precise_fragments_per_object"].get(n, 0) for n in names),
                ]
                for k, r in numbers["fragments"].items()
            ],
        )
    )
    worst = numbers["worst_object"]
    change = f"F0.5 {worst['f05_loss']:+.3f} with colour+edge instead of all six"
    lines += ["", f"Pair by pair, {worst['object']} ({change}):", ""]
    lines.append(
        harness.table(
            list(worst["pairs"][0]),
            [
                [f"{v:.2f}" if isinstance(v, float) else str(v) for v in row.values()]
                for row in worst["pairs"]
            ],
        )
    )
    lines += ["", "Max-smooth selection: share of pairs whose first region misses the object;", ""]
    lines.append("scores with the largest region selected instead:\n")
    lines.append(
        harness.table(
            ["features", "P", "R", "F0.5", *(f"{harness.short(n, 14)} (miss)" for n in names)],
            [
                [
                    k,
                    r["precision"],
                    r["recall"],
                    r["f05"],
                    *(f"{r['objects'][n]['f05']:.3f} ({r['peak_misses'][n]:.2f})" for n in names),
                ]
                for k, r in largest.items()
            ],
        )
    )
    lines += ["", "Geometry features' likelihoods raised to a power (trust), all six features:", ""]
    lines.append(
        harness.table(
            ["trust", "P", "R", "F0.5", *(harness.short(n, 14) for n in names)],
            [
                [
                    str(v),
                    r["precision"],
                    r["recall"],
                    r["f05"],
                    *(r["objects"][n]["f05"] for n in names),
                ]
                for v, r in trust.items()
            ],
        )
    )
    for key, table in numbers["confusion"].items():
        labels = [SHELF, *names]
        lines += ["", f"Where the predicted pixels lie ({key}): share of each target's pixels", ""]
        lines.append(
            harness.table(
                ["target", *(harness.short(n, 14) for n in labels)],
                [[t, *(row.get(n, 0.0) for n in labels)] for t, row in table.items()],
            )
        )
    lines += [
        "",
        "Evidence: mean log-likelihood margin over the best other candidate (train / test):",
        "",
    ]
    lines.append(
        harness.table(
            ["pixels of", *FEATURES],
            [
                [
                    name,
                    *(
                        f"{numbers['evidence_train_pixels'][name][f]:+.2f} / "
                        f"{numbers['evidence_test_pixels'][name][f]:+.2f}"
                        for f in FEATURES
                    ),
                ]
                for name in model.objects
            ],
        )
    )
    lines += ["", "Object geometry (train / test):", ""]
    keys = list(numbers["geometry_train"][names[0]])
    lines.append(
        harness.table(
            ["object", *keys],
            [
                [
                    name,
                    *(
                        f"{numbers['geometry_train'][name][k]:.2f} / "
                        f"{numbers['geometry_test'][name][k]:.2f}"
                        for k in keys
                    ),
                ]
                for name in names
            ],
        )
    )
    harness.write_outputs(args, fig, "\n".join(lines), numbers)


if __name__ == "__main__":
    harness.run(main)
