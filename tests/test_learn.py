"""Learning: the soft F0.5 mirrors the protocol, training helps (the gradient:
tests/test_gradient.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxseg import JaxsegError, Segmenter, load_model, paper_params, save_model
from jaxseg.learn import (
    LearnConfig,
    Learned,
    check_frames,
    frame_counts,
    frozen_mask,
    learn_parameters,
    learning_curve_png,
    make_batches,
    with_pull,
)
from jaxseg.learn.loop import from_slots, optimiser, slots
from jaxseg.learn.soft import soft_f05, soft_precision_recall
from jaxseg.model import fit_model

from .conftest import TRAIN


@pytest.fixture(scope="module")
def small(synthetic_prepared):
    """Two synthetic frames (one canvas shape, every object, 7 pairs) and their batch: the
    frames that learning trains on in all the tests (``TRAIN``), so that the gradient's stages
    compile once for all of them."""
    train = synthetic_prepared._replace(
        frames=[synthetic_prepared.frames[i] for i in TRAIN],
        features=[synthetic_prepared.features[i] for i in TRAIN],
    )
    model = fit_model(train.frames, train.features)
    return train, model, make_batches(train, model, batch_size=2)


@pytest.mark.slow
def test_one_pair_soft_f05_is_optax_dice_with_alpha_08_beta_02():
    rng = np.random.default_rng(0)
    segment = rng.random((1, 2, 6, 7)).astype(np.float32)
    truth = (rng.random((1, 2, 6, 7)) < 0.4).astype(np.float32)
    truth[:, 0] = 0  # slot 0 (shelf) is never a target

    class Batch:
        targets = truth
        true_counts = truth.sum(axis=(2, 3))

    precision, recall = soft_precision_recall(jnp.asarray(segment), Batch)
    s, t = segment[0, 1].reshape(-1), truth[0, 1].reshape(-1)
    dice = optax.losses.dice_loss(
        np.stack([1 - s, s], -1),
        np.stack([1 - t, t], -1),
        alpha=0.8,
        beta=0.2,
        smooth=0.0,
        apply_softmax=False,
        reduction="none",
        axis=0,
    )  # per class; class 1 is the object
    assert float(soft_f05(precision, recall)) == pytest.approx(1 - float(dice[1]), abs=1e-5)


def test_batches_count_leave_one_frame_out(small):
    train, model, batches = small
    (batch,) = batches
    for index in range(2):
        others = sum(
            frame_counts(train.frames[j], train.features[j], model.objects)
            for j in range(2)
            if j != index
        )
        np.testing.assert_allclose(batch.counts[index], others)
        assert not np.allclose(batch.counts[index], model.counts)  # its own pixels left out
    assert batch.true_counts[:, 0].sum() == 0 and (batch.true_counts[:, 1:] > 0).sum() >= 4


def test_a_batch_holds_no_more_frames_than_there_are(small):
    train, model, _ = small
    (batch,) = make_batches(train, model, batch_size=99)
    assert batch.targets.shape[0] == batch.counts.shape[0] == 2


def test_cross_validation_needs_two_training_frames(small):
    train, _, _ = small
    one = train._replace(frames=train.frames[:1], features=train.features[:1])
    with pytest.raises(
        JaxsegError, match="cross-validation needs at least 2 training frames, got 1"
    ):
        learn_parameters(one, LearnConfig(steps=1))  # refused before fitting or compiling
    with pytest.raises(JaxsegError, match=r"include 2 training frames \(b, a\): validation on"):
        check_frames(["a", "b", "c"], ["b", "a", "d"])
    check_frames(["a"], ["b"])  # validation frames apart: fine
    with pytest.raises(JaxsegError, match="include 2 training frames"):
        learn_parameters(train, LearnConfig(steps=1), val=train)  # the API checks as the CLI does
    with pytest.raises(JaxsegError, match="no validation frames"):
        learn_parameters(train, LearnConfig(steps=1), val=one._replace(frames=[], features=[]))


def test_batches_without_leave_one_out_use_the_models_tables(small):
    train, model, (loo,) = small
    (batch,) = make_batches(train, model, batch_size=2, leave_one_out=False)
    for index in range(2):
        np.testing.assert_allclose(batch.counts[index], model.counts)
    np.testing.assert_array_equal(batch.targets, loo.targets)


@pytest.mark.slow
def test_learning_improves_the_soft_score_and_the_model_is_usable(
    tmp_path, small, synthetic_prepared
):
    train, _, _ = small
    learned = learn_parameters(
        train, LearnConfig(steps=8, learning_rate=0.1, batch_size=2, select="early-stop")
    )
    assert isinstance(learned, Learned) and len(learned.history) == 9
    scores = [step.train_f05 for step in learned.history[1:]]
    assert scores[-1] > scores[0]
    assert float(learned.model.params.log_trust.sum()) == 0.0  # trust frozen by default
    path = tmp_path / "learned.json"
    save_model(learned.model, path)
    again = load_model(path)
    test = synthetic_prepared.features[6:8]
    results = Segmenter(again).segment(test, [f.candidates for f in synthetic_prepared.frames[6:8]])
    assert all(r.segments for r in results)
    picture = learning_curve_png(learned)
    assert picture.ndim == 3 and picture.shape[2] == 3


@pytest.mark.slow
def test_frozen_parameters_keep_their_values(small):
    train, _, _ = small
    trust = [name for name in frozen_mask(LearnConfig()) if name.startswith("trust_")]
    assert all(frozen_mask(LearnConfig())[name] for name in trust) and len(trust) == 6
    frozen = ["sigma_hue", "posterior_sigma", "p_uni_edge"]
    heard = []
    config = LearnConfig(
        steps=6, learning_rate=0.1, batch_size=2, eval_every=2, frozen=frozen, select="early-stop"
    )
    learned = learn_parameters(
        train, config, on_validation=lambda step, best: heard.append((step, best))
    )
    assert learned.best_step > 0  # so the kept parameters have been trained
    validated = [step for step in learned.history if step.val_f05 is not None]
    assert [step for step, _ in heard] == validated and [s.step for s in validated] == [0, 2, 4, 6]
    bests = [step.step for step, best in heard if best]
    assert bests[0] == 0 and bests[-1] == learned.best_step
    start, end = paper_params(), learned.model.params
    assert float(end.log_table_sigma[0]) == float(start.log_table_sigma[0])
    assert float(end.log_posterior_sigma) == float(start.log_posterior_sigma)
    assert float(end.logit_p_uni[1]) == float(start.logit_p_uni[1])
    assert float(end.log_table_sigma[1]) != float(start.log_table_sigma[1])  # the rest trains
    with pytest.raises(JaxsegError, match="cannot freeze 'sigma_color'"):
        LearnConfig(learn_trust=True, frozen=["sigma_color"])
    with pytest.raises(JaxsegError, match="cannot freeze 'trust_edge': .* only with --trust"):
        LearnConfig(learn_trust=False, frozen=["sigma_hue", "trust_edge"])
    mask = frozen_mask(LearnConfig(learn_trust=True, frozen=["trust_edge"]))
    assert [name for name in trust if mask[name]] == ["trust_edge"]


@pytest.mark.slow
def test_freezing_zeroes_the_frozen_updates_and_leaves_adams_others():
    config = LearnConfig(learn_trust=True, frozen=["sigma_hue", "posterior_sigma"])
    params = paper_params()
    for again, value in zip(from_slots(slots(params)), params):
        assert again.dtype == value.dtype and np.array_equal(again, value)
    grads = jax.tree.map(lambda x: jnp.cos(jnp.arange(x.size, dtype=jnp.float32)) + 0.5, params)
    grads = jax.tree.map(lambda g, p: g.reshape(p.shape), grads, params)
    adam = optax.adam(config.learning_rate)
    plain, _ = adam.update(grads, adam.init(params))
    frozen = optimiser(config)
    updates, _ = frozen.update(slots(grads), frozen.init(slots(params)))
    updates = from_slots(updates)
    expected = plain._replace(
        log_table_sigma=plain.log_table_sigma.at[0].set(0.0),
        log_posterior_sigma=jnp.zeros((), jnp.float32),
    )
    for got, want in zip(updates, expected):
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_the_pull_is_the_gradient_of_l2_times_the_squared_distance(small):
    start = paper_params()
    params = jax.tree.map(lambda x: x + 0.3 * jnp.cos(jnp.arange(x.size).reshape(x.shape)), start)
    grads = jax.tree.map(jnp.ones_like, start)

    def penalty(p):
        return 0.7 * sum(jnp.sum((a - b) ** 2) for a, b in zip(p, start))

    expected = jax.tree.map(jnp.add, grads, jax.grad(penalty)(params))
    for got, want in zip(with_pull(grads, params, start, 0.7), expected):
        np.testing.assert_allclose(got, want, rtol=1e-6)
    with pytest.raises(JaxsegError, match="l2 must be a finite number >= 0"):
        LearnConfig(steps=1, l2=-1.0)
    with pytest.raises(JaxsegError, match="learning_rate must be a number, got '0.1'"):
        LearnConfig(steps=1, learning_rate="0.1")
    with pytest.raises(JaxsegError, match="steps must be at most 1000000000, got 1000"):
        LearnConfig(steps=10**30)  # a whole number, but no run ends


@pytest.mark.slow
def test_training_stops_when_the_loss_is_no_longer_finite(small):
    train, _, _ = small
    config = LearnConfig(
        steps=6, learning_rate=1e6, batch_size=2, eval_every=10, select="early-stop"
    )
    learned = learn_parameters(train, config)
    assert learned.stopped.endswith(
        "the loss is not finite (the learning rate may be too large, or the temperature too small)"
    )
    assert len(learned.history) < 7 and learned.best_step == 0
    assert all(np.isfinite(leaf).all() for leaf in jax.tree.leaves(learned.model.params))


def interrupt_at(step: int):
    """A progress callback that raises KeyboardInterrupt (Ctrl-C) at its ``step``-th call."""
    calls = []

    def progress(count):
        calls.append(count)
        if len(calls) == step:
            raise KeyboardInterrupt

    return progress


@pytest.mark.slow
def test_ctrl_c_ends_training_with_the_best_parameters_only_when_asked(small):
    train, _, _ = small
    config = LearnConfig(
        steps=10, learning_rate=0.1, batch_size=2, eval_every=2, select="early-stop"
    )
    learned = learn_parameters(train, config, progress=interrupt_at(3), keep_on_interrupt=True)
    assert learned.interrupted and "at step 3: interrupted (Ctrl-C)" in learned.stopped
    assert [step.step for step in learned.history] == [0, 1, 2, 3]
    assert learned.best_step in (0, 2)  # a step that was validated
    with pytest.raises(KeyboardInterrupt):
        learn_parameters(train, config, progress=interrupt_at(3))


@pytest.mark.slow
def test_importing_jaxseg_does_not_start_jax():
    """The learning stages decide their compiler options at their first call, not on import
    (a user may still pick JAX's platform after ``import jaxseg``)."""
    import subprocess
    import sys

    code = "import jaxseg; from jax._src import xla_bridge; print(bool(xla_bridge._backends))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
