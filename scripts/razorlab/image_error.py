"""Image error against a reference: how far a render is from the converged picture.

The renderer writes linear EXR images; errors are computed on them in linear light:
  rmse            root mean square of the per-channel difference
  relative_rmse   rmse / RMS of the reference (scale free, so scenes of any brightness compare)
  relative_mse    mean of (test - ref)^2 / (ref^2 + 0.01) per pixel and channel: the relative
                  MSE of rendering papers, the renderer's `relmse` (razor/render/error_estimate.h)
  mean_flip       NVIDIA's FLIP (HDR mode), the perceptual error a viewer sees (flip-evaluator)
Every function takes numpy arrays of shape (H, W, 3); read_exr() loads one from a file.

estimated_errors() gives the same measures without a reference, from the two half images of a
render (`razor render --half-images`): see its docstring.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_exr(path: str | Path) -> np.ndarray:
    """The RGB channels of an EXR image as float32 (H, W, 3); errors name the file."""
    import OpenEXR  # imported here: the harness itself runs without it

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such image")
    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "RGB" in channels:
            rgb = np.asarray(channels["RGB"].pixels, dtype=np.float32)
        elif all(c in channels for c in "RGB"):
            rgb = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)
        else:
            raise ValueError(f"{path}: no RGB channels (has {sorted(channels)})")
    return rgb


def _check(reference: np.ndarray, test: np.ndarray) -> None:
    if reference.shape != test.shape:
        raise ValueError(f"image sizes differ: reference {reference.shape}, test {test.shape}")
    if not (np.isfinite(reference).all() and np.isfinite(test).all()):
        raise ValueError("an image holds NaN or Inf pixels")


def rmse(reference: np.ndarray, test: np.ndarray) -> float:
    _check(reference, test)
    return float(np.sqrt(np.mean((test.astype(np.float64) - reference) ** 2)))


def relative_rmse(reference: np.ndarray, test: np.ndarray) -> float:
    """rmse divided by the reference's RMS value (0 for identical images)."""
    scale = float(np.sqrt(np.mean(reference.astype(np.float64) ** 2)))
    if scale == 0:
        return 0.0 if rmse(reference, test) == 0 else float("inf")
    return rmse(reference, test) / scale


RELMSE_EPSILON = 0.01  # the renderer's kRelMseEpsilon


def relative_mse(reference: np.ndarray, test: np.ndarray, eps: float = RELMSE_EPSILON) -> float:
    """Mean of (test - reference)^2 / (reference^2 + eps) over every pixel and channel."""
    _check(reference, test)
    ref = reference.astype(np.float64)
    return float(np.mean((test.astype(np.float64) - ref) ** 2 / (ref ** 2 + eps)))


def mean_flip(reference: np.ndarray, test: np.ndarray) -> float:
    """Mean HDR-FLIP error of test against reference (0: indistinguishable, 1: maximal)."""
    import flip_evaluator

    _check(reference, test)
    ref = np.ascontiguousarray(np.maximum(reference, 0), dtype=np.float32)
    tst = np.ascontiguousarray(np.maximum(test, 0), dtype=np.float32)
    _, mean, _ = flip_evaluator.evaluate(ref, tst, "HDR", inputsRGB=False, applyMagma=False)
    return float(mean)


def errors(reference: np.ndarray, test: np.ndarray, flip: bool = True) -> dict[str, float]:
    """Every measure, as columns for a results table."""
    out = {"rmse": rmse(reference, test), "relative_rmse": relative_rmse(reference, test),
           "relative_mse": relative_mse(reference, test)}
    if flip:
        out["mean_flip"] = mean_flip(reference, test)
    return out


def estimated_errors(half_a: np.ndarray, half_b: np.ndarray, samples_a: int, samples_b: int,
                     flip: bool = True) -> dict[str, float]:
    """The sampling error of the image made of two independent halves, without a reference.

    half_a, half_b are the means of each pixel's samples in the two halves (samples_a and
    samples_b of them a pixel); the image is M = (na A + nb B) / n. As the renderer derives it
    (razor/render/error_estimate.h): Var(M) = k E[(A - B)^2] with k = na nb / n^2, so
    d = sqrt(k) (A - B) is a noise of the image's own per-pixel variance. relative_mse and
    relative_rmse put k (A - B)^2 in the place of the squared error and M in the reference's;
    FLIP is not a sum of squares, so its estimate is measured, not derived: the mean of
    FLIP(M, M + d) and FLIP(M, M - d), the image against itself displaced by a noise of its own
    variance (for equal halves, M + d = A and M - d = B). It stands for FLIP(reference, M) as
    far as M may stand for the reference; tests/python/test_image_error.py checks it against a
    known reference.
    """
    if samples_a <= 0 or samples_b <= 0:
        raise ValueError(f"both halves need samples (have {samples_a} and {samples_b})")
    _check(half_a, half_b)
    a, b = half_a.astype(np.float64), half_b.astype(np.float64)
    n = samples_a + samples_b
    mean = (samples_a * a + samples_b * b) / n
    k = samples_a * samples_b / n ** 2
    squared = k * (a - b) ** 2
    mse = float(np.mean(squared))
    reference_squares = max(0.0, float(np.mean(mean ** 2)) - mse)  # E[M^2] = R^2 + Var(M)
    out = {"relative_mse": float(np.mean(squared / (mean ** 2 + RELMSE_EPSILON))),
           "relative_rmse": float(np.sqrt(mse / reference_squares)) if reference_squares > 0 else 0.0}
    if flip:
        d = np.sqrt(k) * (a - b)
        out["mean_flip"] = 0.5 * (mean_flip(mean, mean + d) + mean_flip(mean, mean - d))
    return out
