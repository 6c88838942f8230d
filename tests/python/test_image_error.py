"""Image error measures on images made here (no renderer needed)."""

import numpy as np
import pytest

from razorlab import image_error


def _image(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 2.0, size=(24, 32, 3)).astype(np.float32)


def test_identical_images_have_zero_error():
    a = _image()
    assert image_error.errors(a, a.copy()) == {"rmse": 0.0, "relative_rmse": 0.0, "relative_mse": 0.0, "mean_flip": 0.0}


def test_rmse_and_relative_rmse_follow_their_definitions():
    a = np.ones((4, 4, 3), np.float32)
    b = a + 0.5
    assert image_error.rmse(a, b) == pytest.approx(0.5)
    assert image_error.relative_rmse(a, b) == pytest.approx(0.5)
    assert image_error.relative_rmse(2 * a, 2 * b) == pytest.approx(0.5)  # scale free


def test_flip_grows_with_the_difference():
    a = _image()
    small = image_error.mean_flip(a, a * 1.02)
    large = image_error.mean_flip(a, a * 1.5)
    assert 0 < small < large <= 1


def test_bad_inputs_are_refused_with_a_reason(tmp_path):
    a = _image()
    with pytest.raises(ValueError, match="sizes differ"):
        image_error.rmse(a, a[:, :-1])
    bad = a.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        image_error.rmse(a, bad)
    with pytest.raises(FileNotFoundError, match="no such image"):
        image_error.read_exr(tmp_path / "missing.exr")


def test_reads_the_exr_the_renderer_writes(tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    a = _image()
    path = tmp_path / "a.exr"
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": a}) as f:
        f.write(str(path))
    np.testing.assert_array_equal(image_error.read_exr(path), a)


def _reference_and_halves(noise: float, samples_a: int, samples_b: int, seed: int = 3):
    """A reference with edges and gradients, and the two half means of a render of it whose
    samples scatter around each pixel's value with relative standard deviation `noise`."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:96, 0:128] / 96.0
    reference = np.stack([0.2 + x, 0.5 + 0.4 * np.sin(6 * y), 0.1 + (x + y > 1.0)], axis=-1)
    def half(samples):
        return reference * (1 + noise / np.sqrt(samples) * rng.standard_normal(reference.shape))
    return reference, half(samples_a), half(samples_b)


@pytest.mark.parametrize("samples", [(4, 4), (5, 3)])
def test_the_estimate_from_two_halves_matches_the_error_against_the_reference(samples):
    # The noise is known, so the measured error is the estimate's target: relative MSE within
    # 5% (the mean of 36864 squared differences has a relative standard deviation of 0.7%; M in
    # the reference's place adds about 3 Var/M^2 = 1%), FLIP, whose estimate is not derived,
    # within a factor of 1.25. Both measures are far from their value for twice the noise.
    na, nb = samples
    reference, a, b = _reference_and_halves(0.3, na, nb)
    image = (na * a + nb * b) / (na + nb)
    estimate = image_error.estimated_errors(a, b, na, nb)
    measured = {"relative_mse": image_error.relative_mse(reference, image),
                "relative_rmse": image_error.relative_rmse(reference, image),
                "mean_flip": image_error.mean_flip(reference, image)}
    assert estimate["relative_mse"] == pytest.approx(measured["relative_mse"], rel=0.05)
    assert estimate["relative_rmse"] == pytest.approx(measured["relative_rmse"], rel=0.03)
    assert 1 / 1.25 < estimate["mean_flip"] / measured["mean_flip"] < 1.25
    noisier = image_error.mean_flip(reference, reference + 2 * (image - reference))
    assert noisier / measured["mean_flip"] > 1.25


def test_the_estimate_needs_both_halves():
    a = _image()
    with pytest.raises(ValueError, match="both halves need samples"):
        image_error.estimated_errors(a, a, 1, 0)
    assert image_error.estimated_errors(a, a, 2, 2)["relative_mse"] == 0.0
