"""Likelihood tables: the border rules of the smoothing, empty counts, and the parameters.

The tables themselves are checked against the NumPy transcription, under jit and under vmap, in
tests/test_core.py."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg import make_params
from jaxseg.core.params import describe, paper_params
from jaxseg.core.tables import MAX_BINS, circular_smoothing, clamped_smoothing, likelihood_tables
from jaxseg.features import FEATURES, N_BINS

from . import reference


@pytest.mark.slow
def test_empty_counts_give_uniform_tables_not_nan():
    empty = jnp.zeros((4, len(FEATURES), MAX_BINS))  # the shapes of tests/test_core.py
    tables = likelihood_tables(paper_params(), empty, jnp.array([False] * 4))
    assert np.all(np.isfinite(tables))
    for f, name in enumerate(FEATURES):
        np.testing.assert_allclose(
            np.exp(tables[:, f, : N_BINS[name]]), 1 / N_BINS[name], rtol=1e-5
        )


@pytest.mark.slow
def test_smoothing_matrices_are_the_border_rules():
    """Sizes as in the tables (hue 180 bins, heights 256), so the compiles are shared."""
    circular_histogram, clamped_histogram = np.zeros(180), np.zeros(256)
    circular_histogram[[0, 179]] = clamped_histogram[[0, 255]] = 1.0
    sigma = jnp.float32(2.0)
    circular = np.asarray(circular_smoothing(180, sigma)) @ circular_histogram
    clamped = np.asarray(clamped_smoothing(256, sigma)) @ clamped_histogram
    expected_circular = reference.smooth_circular(circular_histogram, 2.0)
    np.testing.assert_allclose(circular, expected_circular, atol=1e-6)
    np.testing.assert_allclose(clamped, reference.smooth_clamped(clamped_histogram, 2.0), atol=1e-6)
    assert circular[1] == pytest.approx(circular[178]) and circular[90] < 1e-4  # wraps around
    assert circular[1] > 0.1  # bin 0's mass reaches bin 1 and bin 179's, bin 178
    assert clamped[0] == pytest.approx(clamped[255]) and clamped[0] > 0.5  # edges replicate
    assert clamped[128] < 1e-4


def test_params_round_trip_and_refuse_bad_values():
    values = describe(make_params(posterior_sigma=2.5, p_uni={"edge": 0.1}))
    assert values["posterior_sigma"] == pytest.approx(2.5)
    assert values["p_uni_edge"] == pytest.approx(0.1)
    assert values["sigma_hue"] == 3.0 and values["shelf_prior"] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="positive"):
        make_params(table_sigma={"hue": 0.0})
    with pytest.raises(ValueError, match="between 0 and 1"):
        make_params(p_uni={"color": 1.0})
