"""Image errors against a reference render, joined into the results table."""

import numpy as np
import pandas as pd
import pytest

from razorlab import accuracy

OpenEXR = pytest.importorskip("OpenEXR")


def _write(path, image):
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": image.astype(np.float32)}) as f:
        f.write(str(path))


def test_errors_join_by_scene_and_copy_to_repetitions(tmp_path):
    base = np.full((8, 8, 3), 0.5, np.float32)
    (tmp_path / "images").mkdir()
    _write(tmp_path / "images/ref.exr", base)
    _write(tmp_path / "images/coarse.exr", base * 1.2)
    rows = []
    for rep in range(2):
        for job, setting in (("ref", "reference"), ("coarse", "mp8")):
            rows.append({"job_id": job, "repetition": rep, "status": "ok", "setting": setting, "variant": "full",
                         "scene": "forest", "scene_size": 1, "scene_seed": None, "frame": 0, "width": 8, "height": 8,
                         "image_exr": f"images/{job}.exr" if rep == 0 else None})
    rows.append({"job_id": "other", "repetition": 0, "status": "ok", "setting": "mp8", "variant": "full",
                 "scene": "courtyard", "scene_size": 1, "scene_seed": None, "frame": 0, "width": 8, "height": 8,
                 "image_exr": "images/coarse.exr"})
    out = accuracy.add_image_errors(pd.DataFrame(rows), tmp_path, {"setting": "reference"})
    coarse = out[out["job_id"] == "coarse"]
    assert len(coarse) == 2
    assert coarse["image_relative_rmse"].tolist() == pytest.approx([0.2, 0.2])
    assert (coarse["image_mean_flip"] > 0).all()
    assert (out[out["job_id"] == "ref"]["image_rmse"] == 0).all()
    other = out[out["job_id"] == "other"].iloc[0]
    assert np.isnan(other["image_rmse"]) and "no reference image" in other["image_error_note"]
