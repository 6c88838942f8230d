"""Image error against a reference: how far a render is from the converged picture.

The renderer writes linear EXR images; errors are computed on them in linear light:
  rmse            root mean square of the per-channel difference
  relative_rmse   rmse / RMS of the reference (scale free, so scenes of any brightness compare)
  mean_flip       NVIDIA's FLIP (HDR mode), the perceptual error a viewer sees (flip-evaluator)
Every function takes numpy arrays of shape (H, W, 3); read_exr() loads one from a file.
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


def mean_flip(reference: np.ndarray, test: np.ndarray) -> float:
    """Mean HDR-FLIP error of test against reference (0: indistinguishable, 1: maximal)."""
    import flip_evaluator

    _check(reference, test)
    ref = np.ascontiguousarray(np.maximum(reference, 0), dtype=np.float32)
    tst = np.ascontiguousarray(np.maximum(test, 0), dtype=np.float32)
    _, mean, _ = flip_evaluator.evaluate(ref, tst, "HDR", inputsRGB=False, applyMagma=False)
    return float(mean)


def errors(reference: np.ndarray, test: np.ndarray, flip: bool = True) -> dict[str, float]:
    """All three measures, as columns for a results table."""
    out = {"rmse": rmse(reference, test), "relative_rmse": relative_rmse(reference, test)}
    if flip:
        out["mean_flip"] = mean_flip(reference, test)
    return out
