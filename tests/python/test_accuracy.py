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


def test_a_named_reference_variant_judges_every_renderer_by_the_same_image(tmp_path):
    """With {"variant": "full"} the Embree rows are measured against Razor's reference, not
    their own: Embree's render of the reference setting then has an error, Razor's has none."""
    from razorlab import image_error

    (tmp_path / "images").mkdir()
    images = {"full_ref": 0.5, "embree_ref": 0.52, "full_base": 0.6, "embree_base": 0.6}
    for name, value in images.items():
        _write(tmp_path / f"images/{name}.exr", np.full((8, 8, 3), value, np.float32))
    rows = [{"job_id": name, "repetition": 0, "status": "ok", "variant": name.split("_")[0],
             "setting": "reference" if name.endswith("ref") else "base", "scene": "forest", "scene_size": 1,
             "scene_seed": None, "frame": 0, "width": 8, "height": 8, "image_exr": f"images/{name}.exr"}
            for name in images]
    out = accuracy.add_image_errors(pd.DataFrame(rows), tmp_path, {"setting": "reference", "variant": "full"})
    err = out.set_index("job_id")["image_relative_rmse"]
    assert err["full_ref"] == 0
    assert err["embree_ref"] == pytest.approx(0.04)  # its distance from Razor's reference
    assert err["full_base"] == pytest.approx(0.2) and err["embree_base"] == pytest.approx(0.2)
    within = accuracy.add_image_errors(pd.DataFrame(rows), tmp_path, {"setting": "reference"})
    own = within.set_index("job_id")["image_relative_rmse"]
    assert own["embree_ref"] == 0  # without the variant each renderer has its own reference
    assert own["embree_base"] == pytest.approx(image_error.relative_rmse(
        np.full((8, 8, 3), 0.52, np.float32), np.full((8, 8, 3), 0.6, np.float32)))


def test_effect_costs_read_their_images_beside_their_csv(tmp_path):
    """effect_cost's image errors come from the images of the CSV's own folder (results/full's
    for the full preset), not from results/ wherever the CSV lives."""
    from razorlab import analysis
    from razorlab.plots import effect_cost

    full = tmp_path / "results" / "full"
    (full / "images").mkdir(parents=True)
    base = np.full((8, 8, 3), 0.5, np.float32)
    _write(full / "images/full.exr", base)
    _write(full / "images/no_bump.exr", base * 1.1)
    rows = [{"status": "ok", "scene": effect_cost.FULL, "job_index": 0, "repetition": 0, "time_total_s": 2.0,
             "image_exr": "images/full.exr"},
            {"status": "ok", "scene": "scenes/textured/no_bump.json", "job_index": 1, "repetition": 0,
             "time_total_s": 1.5, "image_exr": "images/no_bump.exr"}]
    pd.DataFrame(rows).to_csv(full / "effect_cost.csv", index=False)
    tab = effect_cost.table(analysis.load(full / "effect_cost.csv")).set_index("left_out")
    assert tab.loc["none", "image_relative_rmse"] == pytest.approx(0.0)
    assert tab.loc["bump", "image_relative_rmse"] == pytest.approx(0.1, rel=1e-5)
    assert tab.loc["bump", "time_saved_s"] == pytest.approx(0.5)
