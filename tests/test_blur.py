"""The Gaussian blur at the pipeline's radius equals OpenCV's GaussianBlur, borders included.

Against the transcription at a short radius, under jit and under vmap: tests/test_core.py."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg.core.blur import RADIUS, folded_blur, gaussian_blur, reflect_pad


@pytest.mark.parametrize(
    "shape, sigma", [((37, 53), 4.0), ((9, 200), 2.5), ((64, 12), 6.0), ((5, 5), 4.0)]
)
def test_blur_equals_opencv_within_1e5(shape, sigma):
    """Tolerance 1e-5 absolute on values in [0, 1], float32, REFLECT_101 borders; crops
    narrower than the radius reflect more than once."""
    rng = np.random.default_rng(0)
    image = rng.random((2, *shape)).astype(np.float32)
    expected = np.stack([cv2.GaussianBlur(channel, (31, 31), sigma) for channel in image])
    got = np.asarray(gaussian_blur(reflect_pad(image, RADIUS), jnp.float32(sigma)))
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_reflect_pad_grows_to_a_canvas_as_opencv_reflects():
    image = np.arange(12, dtype=np.int32).reshape(3, 4)
    padded = reflect_pad(image, 2, canvas=(5, 7))
    assert padded.shape == (9, 11)
    expected = cv2.copyMakeBorder(image, 2, 4, 2, 5, cv2.BORDER_REFLECT_101)
    np.testing.assert_array_equal(padded, expected)


@pytest.mark.parametrize("shape, sigma", [((41, 57), 4.0), ((9, 120), 2.5)])
@pytest.mark.slow
def test_folded_blur_equals_the_exact_blur_within_rounding(shape, sigma):
    """The fast path's blur sums mirrored samples first: the exact blur's numbers within 1e-6
    on values in [0, 1] (rounding), not bit for bit."""
    rng = np.random.default_rng(1)
    padded = reflect_pad(rng.random((2, *shape)).astype(np.float32), RADIUS)
    exact = np.asarray(gaussian_blur(padded, jnp.float32(sigma)))
    folded = np.asarray(folded_blur(padded, jnp.float32(sigma)))
    np.testing.assert_allclose(folded, exact, rtol=0, atol=1e-6)
    assert folded.shape == exact.shape == shape[:0] + (2, *shape)
