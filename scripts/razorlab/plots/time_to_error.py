"""Time to error (issue 18, item 3): calibration of `--target-error`, its time against fixed
samples per pixel at equal error, and Razor's time against the Embree tracer's at equal error.
A target run chooses its samples per pixel and its shadow and AO rays per sample (the table
keeps the counts of its last pass); the fixed sweep keeps the balanced preset's 4 and 4.

Every error here is the relative MSE (the renderer's `relmse`, mean of err^2 / (ref^2 + 0.01)):
  requested   the target a `target<E>` run was given
  estimated   what the renderer estimated at its end, from its two half-sample films
  measured    against the same renderer's converged reference (image_relative_mse), less the
              reference's own estimated relmse: the two noises are independent, so the raw
              measure is the test's error plus the reference's (measured_raw keeps it)
A run that stopped at its first pass (2 spp, the fewest a target run renders) had beaten its
target before the controller chose anything: it is shown and counted apart, not scored as a
calibration point (its measured error is below the target by whatever the scene allows).

Curves: per scene and renderer, the time-to-error curve is the Pareto front (time against
measured error) of all its runs, targets and fixed spp together; a time at an error between two
points is read off it by interpolation in log-log (time ~ 1/error between points), never
extrapolated beyond its ends.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .. import analysis, paper
from .base import FigureContext, busy_note, plt, save

TIME = "time_total_s"
REFERENCE = "reference"
FIRST_PASS_SPP = 2  # renderToTarget's first pass (razor/render/renderer.cpp)
BAND = 1.5  # the "within 1.5x of the requested error"
RAZOR = "full"
RENDERER_NAMES = {"full": "Razor", "embree": "Embree tracer"}
_TARGET = re.compile(r"^target([0-9.e+-]+)$")
_FIXED = re.compile(r"^spp([0-9]+)$")
# target_error_shadow_rays / _ao_rays: the counts a target run settled on (its last pass's; the
# renderer chooses them with the samples, razor/render/progressive_plan.h).
METRICS = [TIME, "wall_s", "image_relative_mse", "image_mean_flip", "sampling_error_relmse",
           "target_error_spp", "target_error_reached", "target_error_shadow_rays", "target_error_ao_rays",
           "reported_spp"]


def renderer(variant: str) -> str:
    return RENDERER_NAMES.get(variant, variant)


def requested_error(setting: str) -> float:
    """target0.003 -> 0.003; NaN for any other setting."""
    m = _TARGET.match(str(setting))
    return float(m.group(1)) if m else math.nan


def fixed_spp(setting: str) -> float:
    """spp16 -> 16; NaN for any other setting."""
    m = _FIXED.match(str(setting))
    return float(m.group(1)) if m else math.nan


def scene_label(row: pd.Series) -> str:
    name = Path(str(row["scene"])).parent.name if str(row["scene"]).endswith(".json") else str(row["scene"])
    size = f" size {int(row['scene_size'])}" if pd.notna(row.get("scene_size")) else ""
    return f"{name}{size}"


def _numeric(df: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    """The columns as numbers (a CSV's True/False/blank reads as objects)."""
    out = df.copy()
    for col in columns:
        if col in out:
            out[col] = pd.to_numeric(out[col].map(lambda v: {True: 1.0, False: 0.0, "True": 1.0, "False": 0.0}.get(v, v)),
                                     errors="coerce")
    return out


def runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per scene, renderer and setting (medians over repetitions): kind (target / fixed
    / reference), requested, spp, estimated, measured (net and raw), measured over requested,
    whether it is within the band or stopped at its first pass, and the time."""
    ok = _numeric(analysis.ok_rows(df), METRICS)
    med = analysis.medians(ok, [m for m in METRICS if m in ok.columns])
    if med.empty or "setting" not in med or "image_relative_mse" not in med:
        return med
    med["scene_label"] = med.apply(scene_label, axis=1)
    med["requested"] = med["setting"].map(requested_error)
    med["kind"] = np.where(med["requested"].notna(), "target",
                           np.where(med["setting"] == REFERENCE, REFERENCE, "fixed"))
    chosen = med["target_error_spp"] if "target_error_spp" in med else pd.Series(math.nan, index=med.index)
    med["spp_rendered"] = chosen.fillna(med["spp"])
    for knob in ("shadow_rays", "ao_rays"):  # what a target run chose; blank for the fixed sweep
        med[knob] = med[f"target_error_{knob}"] if f"target_error_{knob}" in med else math.nan
    med["estimated"] = med.get("sampling_error_relmse", math.nan)
    refs = med[med["kind"] == REFERENCE].set_index(["scene_label", "variant"])["estimated"]
    med["reference_estimated"] = [refs.get((s, v), math.nan) for s, v in zip(med["scene_label"], med["variant"])]
    med["measured_raw"] = med["image_relative_mse"]
    med["measured"] = med["measured_raw"] - med["reference_estimated"]
    med["measured_over_requested"] = med["measured"] / med["requested"]
    med["first_pass_only"] = (med["kind"] == "target") & (med["spp_rendered"] <= FIRST_PASS_SPP)
    ratio = med["measured_over_requested"]
    med["within_band"] = np.where(med["kind"] == "target", (ratio <= BAND) & (ratio >= 1 / BAND), np.nan)
    keep = ["scene_label", "scene", "scene_size", "width", "height", "variant", "setting", "kind", "requested",
            "spp_rendered", "shadow_rays", "ao_rays", "estimated", "measured", "measured_raw", "reference_estimated",
            "measured_over_requested", "within_band", "first_pass_only", TIME, "n"]
    med = med[[c for c in keep if c in med.columns]]
    order = {"target": 0, "fixed": 1, REFERENCE: 2}
    return (med.assign(_order=med["kind"].map(order), _requested=-med["requested"])
            .sort_values(["scene_label", "variant", "_order", "_requested", "spp_rendered"])
            .drop(columns=["_order", "_requested"]).reset_index(drop=True))


def table(df: pd.DataFrame) -> pd.DataFrame:
    """The report's table: runs() without the columns every row shares."""
    tab = runs(df)
    return tab.drop(columns=[c for c in ("scene", "scene_size", "width", "height", "reference_estimated")
                             if c in tab])


def calibration(tab: pd.DataFrame) -> pd.DataFrame:
    """The target runs: requested, estimated, measured, spp, time per scene and renderer."""
    cols = ["scene_label", "variant", "requested", "estimated", "measured", "measured_raw",
            "measured_over_requested", "within_band", "first_pass_only", "spp_rendered", "shadow_rays", "ao_rays", TIME]
    return tab[tab["kind"] == "target"][[c for c in cols if c in tab]].reset_index(drop=True)


def share_within_band(tab: pd.DataFrame) -> tuple[float, int, int]:
    """Share of the scored target runs (not stopped at their first pass) whose measured error
    is within BAND of the requested, either side; and how many were scored and left out."""
    targets = calibration(tab)
    scored = targets[~targets["first_pass_only"].astype(bool) & targets["measured"].notna()]
    share = float(scored["within_band"].astype(bool).mean()) if len(scored) else math.nan
    return share, len(scored), len(targets) - len(scored)


def curve(points: pd.DataFrame, error: str = "measured") -> pd.DataFrame:
    """The time-to-error curve of a set of runs: their Pareto front (no run both faster and more
    accurate), by rising error; runs without a positive error are left out."""
    pts = points[points[error] > 0]
    return analysis.pareto_front(pts, TIME, error).sort_values(error)


def time_at(front: pd.DataFrame, errors, error: str = "measured") -> np.ndarray:
    """The curve's time at each error, interpolated in log-log; NaN outside its ends."""
    if front.empty:
        return np.full(np.shape(errors), np.nan)
    x, y = np.log(front[error].to_numpy(float)), np.log(front[TIME].to_numpy(float))
    return np.exp(np.interp(np.log(np.asarray(errors, float)), x, y, left=np.nan, right=np.nan))


def target_against_fixed(tab: pd.DataFrame) -> pd.DataFrame:
    """Each target run's time over the fixed-spp curve's time at its own measured error (below
    1: the target run was faster), and over the cheapest single fixed setting at least as
    accurate (NaN when no fixed setting is)."""
    rows = []
    for (scene, variant), part in tab.groupby(["scene_label", "variant"], sort=False):
        fixed = part[part["kind"] == "fixed"]
        front = curve(fixed)
        for _, run in part[part["kind"] == "target"].iterrows():
            as_good = fixed[fixed["measured"] <= run["measured"]]
            best = as_good[TIME].min() if len(as_good) else math.nan
            rows.append({"scene_label": scene, "variant": variant, "setting": run["setting"],
                         "measured": run["measured"], TIME: run[TIME],
                         "fixed_curve_time_s": float(time_at(front, [run["measured"]])[0]),
                         "best_single_time_s": best})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    out["over_fixed_curve"] = out[TIME] / out["fixed_curve_time_s"]
    out["over_best_single"] = out[TIME] / out["best_single_time_s"]
    return out


def geometric_mean(values) -> float:
    values = np.asarray([v for v in values if v > 0 and np.isfinite(v)], float)
    return float(np.exp(np.log(values).mean())) if len(values) else math.nan


def razor_over_embree(tab: pd.DataFrame) -> pd.DataFrame:
    """Per scene and requested error (each where both renderers' curves reach it): Razor's time
    over the Embree tracer's at equal measured error."""
    rows = []
    levels = sorted(tab["requested"].dropna().unique())
    for scene, part in tab.groupby("scene_label", sort=False):
        fronts = {v: curve(p[p["kind"] != REFERENCE]) for v, p in part.groupby("variant")}
        if RAZOR not in fronts or "embree" not in fronts:
            continue
        razor, embree = time_at(fronts[RAZOR], levels), time_at(fronts["embree"], levels)
        for level, r, e in zip(levels, razor, embree):
            rows.append({"scene_label": scene, "error": level, "razor_time_s": r, "embree_time_s": e,
                         "razor_over_embree": r / e})
    return pd.DataFrame(rows)


def has_errors(tab: pd.DataFrame) -> bool:
    """Whether any run has a positive measured error (a log axis needs one)."""
    return "measured" in tab and bool((tab["measured"] > 0).any())


def _log_axes(ax) -> None:
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(subs=(1.0, 3.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.grid(alpha=0.3, which="both")


def provenance(df: pd.DataFrame) -> str:
    """What produced the figure: engine commit, variants, ISA, scale, machine."""
    ok = analysis.ok_rows(df)
    m = analysis.machine_summary(ok)
    dirty = "+dirty" if m["git_dirty"] is True else ""
    isa = ", ".join(sorted(str(v) for v in ok.get("switch_trace_isa", pd.Series(dtype=object)).dropna().unique()))
    variants = ", ".join(f"{renderer(v)} ({v})" for v in dict.fromkeys(ok.get("variant", [])))
    return (f"engine {m['git_commit']}{dirty}, {variants}, ISA {isa or '?'}; {analysis.scale_text(ok)}; "
            f"{m['cpu']}, {m['cores']} cores")


def _calibration_panel(ax, tab: pd.DataFrame, colors: dict, markers: dict) -> None:
    targets = calibration(tab)
    targets = targets[targets["measured"] > 0]
    for (scene, variant), part in targets.groupby(["scene_label", "variant"], sort=False):
        for first, pts in part.groupby("first_pass_only"):
            ax.scatter(pts["requested"], pts["measured"], marker=markers[scene], s=36, zorder=3,
                       facecolors="none" if first else colors[variant], edgecolors=colors[variant],
                       label=f"{scene}, {renderer(variant)}" + (" (first pass only)" if first else ""))
        ax.scatter(part["requested"], part["estimated"], marker="_", s=60, zorder=3, color=colors[variant])
    if targets.empty:
        return
    lo, hi = targets["requested"].min() / 2, targets["requested"].max() * 2
    x = np.geomspace(lo, hi, 50)
    ax.plot(x, x, color="k", linewidth=1, label="measured = requested")
    ax.fill_between(x, x / BAND, x * BAND, color="0.85", zorder=0, label=f"within {BAND:g}x")
    _log_axes(ax)
    ax.set_xlabel("requested relmse (--target-error)", fontsize=8)
    ax.set_ylabel("measured relmse (against the reference); -: estimated", fontsize=8)
    share, scored, apart = share_within_band(tab)
    ax.set_title(f"Calibration: {share:.0%} of {scored} runs within {BAND:g}x ({apart} stopped at the first pass)",
                 fontsize=8)
    ax.legend(fontsize=5, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2)  # below: the points fill the panel


def _time_panel(ax, part: pd.DataFrame, scene: str, colors: dict) -> None:
    if not has_errors(part):
        ax.text(0.5, 0.5, f"{scene}: no image errors", ha="center", va="center", transform=ax.transAxes)
        return
    for variant, pts in part[part["kind"] != REFERENCE].groupby("variant", sort=False):
        pts = pts[pts["measured"] > 0]
        fixed, target = pts[pts["kind"] == "fixed"], pts[pts["kind"] == "target"]
        ax.plot(fixed["measured"], fixed[TIME], marker="o", linestyle=":", color=colors[variant],
                label=f"{renderer(variant)}, fixed spp")
        for _, row in fixed.iterrows():
            ax.annotate(f"{row['spp_rendered']:g}", (row["measured"], row[TIME]), fontsize=6, xytext=(2, 2),
                        textcoords="offset points")
        ax.scatter(target["measured"], target[TIME], marker="*", s=70, color=colors[variant],
                   label=f"{renderer(variant)}, --target-error")
        front = curve(pts)
        ax.plot(front["measured"], front[TIME], color=colors[variant], alpha=0.4, linewidth=3)
    _log_axes(ax)
    ax.set_title(f"{scene}: time to error (labels: spp; thick: the Pareto curve)", fontsize=8)
    ax.set_xlabel("measured relmse", fontsize=8)
    ax.set_ylabel("frame time (s)", fontsize=8)
    ax.legend(fontsize=6)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """Calibration (requested against measured, y = x and the 1.5x band), then per scene the
    time against measured error of each renderer, log-log; a note where no run has an error."""
    tab = runs(df)
    scenes = list(dict.fromkeys(tab.get("scene_label", [])))
    fig, axes = plt.subplots(1, 1 + len(scenes), figsize=(4.2 * (1 + len(scenes)), 4.0), squeeze=False)
    order = sorted(dict.fromkeys(tab.get("variant", [])), key=lambda v: v != RAZOR)
    colors = {v: f"C{i}" for i, v in enumerate(order)}
    markers = {s: m for s, m in zip(scenes, "osD^vP")}
    if not has_errors(tab):
        for ax in axes[0]:
            ax.text(0.5, 0.5, "no image errors in the CSV", ha="center", va="center", transform=ax.transAxes)
    else:
        _calibration_panel(axes[0][0], tab, colors, markers)
        for ax, scene in zip(axes[0][1:], scenes):
            _time_panel(ax, tab[tab["scene_label"] == scene], scene, colors)
    fig.suptitle(f"Time to error (relmse against each renderer's converged reference); {provenance(df)}"
                 f"{busy_note(df)}", fontsize=9)
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    """The issue's two targets, and Razor's speed over the Embree tracer at equal error beside
    the paper's Figure 7 (against Mental Ray: indicative)."""
    tab = runs(df)
    if "measured" not in tab:
        return []
    ok = analysis.ok_rows(df)
    whole = analysis.scale_text(ok)

    def scale(scene: str) -> str:
        first = tab[tab["scene_label"] == scene].iloc[0]
        return analysis.scale_of(ok, first)

    out = []
    band = paper.anchor("issue18_target_error_within_band")
    share, scored, apart = share_within_band(tab)
    out.append(paper.Comparison(
        quantity=f"Share of --target-error runs with measured relmse within {BAND:g}x of the requested",
        paper=band["value"], ours=share, unit="", sense="higher",
        ours_conditions=f"{scored} runs scored, {apart} stopped at the first pass left out",
        paper_conditions=band["conditions"], source=band["source"], scale=whole))
    speed = paper.anchor("issue18_target_error_over_fixed")
    versus = target_against_fixed(tab)
    for (scene, variant), part in versus.groupby(["scene_label", "variant"], sort=False) if len(versus) else []:
        ratios = part["over_fixed_curve"].dropna()
        out.append(paper.Comparison(
            quantity=f"--target-error time / fixed-spp time at equal measured error, {scene}, {renderer(variant)}",
            paper=speed["value"], ours=geometric_mean(ratios), unit="x", sense="lower",
            ours_conditions=f"geometric mean over {len(ratios)} target runs inside the sweep's range",
            paper_conditions=speed["conditions"], source=speed["source"], scale=scale(scene)))
    figure7 = paper.anchor("batch_speedup_vs_mental_ray")
    ratio = razor_over_embree(tab)
    for scene, part in ratio.groupby("scene_label", sort=False) if len(ratio) else []:
        values = part["razor_over_embree"].dropna()
        out.append(paper.Comparison(
            quantity=f"Razor's speedup over the Embree tracer at equal relmse (Embree time / Razor time), {scene}",
            paper=figure7["value"], ours=1 / geometric_mean(values) if len(values) else math.nan, unit="x",
            sense="higher", ours_conditions=f"geometric mean over {len(values)} error levels both curves reach",
            paper_conditions=figure7["conditions"], source=figure7["source"], like_for_like=False, scale=scale(scene),
            caveats=["The paper's is Razor against Mental Ray at its batch setting (1024x1024, Courtyard and "
                     "Forest); ours is against the Embree tracer, balanced quality, small frames, at equal "
                     "measured sampling error."]))
    return out


def _rays(row: pd.Series) -> str:
    """' at S shadow, A AO rays' where the run chose them (its last pass's counts)."""
    shadow, ao = row.get("shadow_rays", math.nan), row.get("ao_rays", math.nan)
    return f" at {shadow:g} shadow, {ao:g} AO rays" if pd.notna(shadow) and pd.notna(ao) else ""


def _ratio(value: float) -> str:
    return f"{value:.2f}x" if np.isfinite(value) else "outside the sweep"


def notes(df: pd.DataFrame) -> list[str]:
    """The calibration table in words per scene, the per-level ratio, and how measured is made."""
    tab = runs(df)
    if "measured" not in tab:
        return ["No image errors in the CSV (no reference image?)."]
    lines = []
    for (scene, variant), part in calibration(tab).groupby(["scene_label", "variant"], sort=False):
        text = "; ".join(f"{r['requested']:g}: estimated {r['estimated']:.3g}, measured {r['measured']:.3g} "
                         f"({r['measured_over_requested']:.2f}x{', first pass' if r['first_pass_only'] else ''}), "
                         f"{r['spp_rendered']:g} spp{_rays(r)}, {r[TIME]:.3g} s" for _, r in part.iterrows())
        lines.append(f"{scene}, {renderer(variant)}, requested -> {text}.")
    versus = target_against_fixed(tab)
    if len(versus):
        for (scene, variant), part in versus.groupby(["scene_label", "variant"], sort=False):
            text = ", ".join(f"{r['setting']} {_ratio(r['over_fixed_curve'])} (best single setting "
                             f"{_ratio(r['over_best_single'])})" for _, r in part.iterrows())
            lines.append(f"{scene}, {renderer(variant)}, --target-error time over the fixed-spp curve at its "
                         f"measured error: {text}.")
    ratio = razor_over_embree(tab)
    for scene, part in ratio.groupby("scene_label", sort=False) if len(ratio) else []:
        text = ", ".join(f"{r['error']:g}: {r['razor_over_embree']:.2f}x ({r['razor_time_s']:.3g} s / "
                         f"{r['embree_time_s']:.3g} s)" for _, r in part.iterrows() if np.isfinite(r["razor_over_embree"]))
        lines.append(f"{scene}, Razor's time over the Embree tracer's at equal measured relmse: {text or 'no common error'}.")
    refs = tab[tab["kind"] == REFERENCE]
    lines.append("Measured relmse is against the same renderer's reference, less the reference's own estimated "
                 "relmse (" + ", ".join(f"{r['scene_label']} {renderer(r['variant'])} {r['estimated']:.2g} at "
                                        f"{r['spp_rendered']:g} spp" for _, r in refs.iterrows()) + ").")
    return lines
