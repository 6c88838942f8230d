"""Image error measures on images made here (no renderer needed)."""

import numpy as np
import pytest

from razorlab import image_error


def _image(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 2.0, size=(24, 32, 3)).astype(np.float32)


def test_identical_images_have_zero_error():
    a = _image()
    assert image_error.errors(a, a.copy()) == {"rmse": 0.0, "relative_rmse": 0.0, "mean_flip": 0.0}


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
