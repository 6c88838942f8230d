"""What accuracy costs in time: image error against frame time, one panel per quality knob and
one with every setting, each renderer's points and its Pareto front (no other setting of that
renderer both faster and more accurate), per scene; rows for HDR-FLIP and relative RMSE.

The report's notes answer the question in numbers: at equal settings, how much longer one
renderer takes; at equal time (the best error each renderer reaches within Razor's base frame
time), how far apart their errors are; and how far apart the two converge (the Embree
tracer's render of the reference setting against Razor's reference).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .. import analysis
from .base import FigureContext, busy_note, plt, save

TIME = "time_total_s"
ERRORS = [("image_mean_flip", "HDR-FLIP (mean)"), ("image_relative_rmse", "relative RMSE")]
METRICS = [TIME, "time_build_s", "time_trace_s", "time_shade_s", "image_mean_flip", "image_relative_rmse",
           "image_rmse", "rays_total", "micropolygons", "phase_one_vertices", "shadow_rays", "ao_rays",
           "micropolygon_pixels"]
SMALLER_IS_FINER = {"mp"}  # the other knobs are counts: more is finer
KNOB_COLUMNS = {"spp": "spp", "shadow": "shadow_rays", "ao": "ao_rays", "mp": "micropolygon_pixels"}  # as reported
KNOBS = {"spp": "samples per pixel", "shadow": "shadow rays per sample per light",
         "ao": "AO rays per sample", "mp": "micropolygon edge (px): LOD and phase-one shading rate"}
BASE, REFERENCE, RAZOR = "base", "reference", "full"
RENDERER_NAMES = {"full": "Razor", "embree": "Embree tracer"}
_LABEL = re.compile(r"^([a-z]+?)([0-9.]+)$")


def knob_of(label: str) -> tuple[str, float]:
    """A setting label as (knob, value): spp16 -> ("spp", 16.0); base and reference as is."""
    m = _LABEL.match(str(label))
    if m and m.group(1) in KNOBS:
        return m.group(1), float(m.group(2))
    return str(label), math.nan


def renderer(variant: str) -> str:
    return RENDERER_NAMES.get(variant, variant)


def _scene_label(row: pd.Series) -> str:
    size = f" size {int(row['scene_size'])}" if pd.notna(row.get("scene_size")) else ""
    return f"{row['scene']}{size}"


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Per scene, renderer and setting: knob, value, median time, errors, and whether the point
    is on its renderer's Pareto front (by HDR-FLIP)."""
    med = analysis.medians(analysis.ok_rows(df), [m for m in METRICS if m in df.columns])
    if med.empty or "setting" not in med:
        return med
    knobs = med["setting"].map(knob_of)
    med = med.assign(knob=[k for k, _ in knobs], value=[v for _, v in knobs])
    med["pareto"] = False
    swept = med[med["setting"] != REFERENCE]
    for _, part in swept.groupby(["scene", "scene_size", "variant"], dropna=False):
        if "image_mean_flip" in part:
            med.loc[analysis.pareto_front(part, TIME, "image_mean_flip").index, "pareto"] = True
    keep = ["scene", "scene_size", "width", "height", "variant", "setting", "knob", "value", *KNOB_COLUMNS.values(),
            TIME, "image_mean_flip", "image_relative_rmse", "image_rmse", "pareto", "time_build_s", "micropolygons", "n"]
    med = med[[c for c in keep if c in med.columns]]
    return med.sort_values(["scene", "scene_size", "variant", "knob", "value"]).reset_index(drop=True)


def _knob_points(part: pd.DataFrame, knob: str) -> pd.DataFrame:
    """A knob's sweep: its own settings and the base (its value as the renderer reported it),
    in the order of the knob's value."""
    pts = part[(part["knob"] == knob) | (part["setting"] == BASE)].copy()
    column = KNOB_COLUMNS[knob]
    if column in pts:
        pts.loc[pts["setting"] == BASE, "value"] = pts.loc[pts["setting"] == BASE, column]
    return pts.sort_values("value")


def _panel(ax, part: pd.DataFrame, knob: str | None, error: str, colors: dict) -> None:
    """One knob's points per renderer (knob None: every setting and the Pareto fronts)."""
    for variant, pts in part.groupby("variant", sort=False):
        pts = pts[pts[error] > 0]  # log axes; the reference itself has error 0
        if knob is None:
            ax.scatter(pts[TIME], pts[error], s=12, alpha=0.5, color=colors[variant])
            front = analysis.pareto_front(pts, TIME, error)
            ax.plot(front[TIME], front[error], marker="o", color=colors[variant],
                    label=f"{renderer(variant)} Pareto front")
            continue
        line = _knob_points(pts, knob)
        ax.plot(line[TIME], line[error], marker="o", color=colors[variant], label=renderer(variant))
        for _, row in line.iterrows():
            ax.annotate(f"{row['value']:g}", (row[TIME], row[error]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    _log_axes(ax)


def _log_axes(ax) -> None:
    """Log axes labelled with plain numbers, minor labels off; a y range of under 2x (a knob
    that hardly changes the error) goes linear, where a log axis would show no label at all."""
    ax.set_xscale("log")
    lo, hi = ax.get_ylim()
    ax.set_yscale("log" if lo > 0 and hi / lo >= 2 else "linear")
    for axis in (ax.xaxis, ax.yaxis) if ax.get_yscale() == "log" else (ax.xaxis,):
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.grid(alpha=0.3, which="both")


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """Rows: (scene, error measure); columns: one per knob, then every setting with the fronts."""
    tab = table(df)
    swept = tab[tab["setting"] != REFERENCE] if "setting" in tab else tab.iloc[0:0]
    scenes = list(dict.fromkeys(swept.apply(_scene_label, axis=1))) if not swept.empty else []
    errors = [(c, name) for c, name in ERRORS if c in swept and swept[c].notna().any()]
    rows = [(s, e) for s in scenes for e in errors]
    columns = [*KNOBS, None]
    fig, axes = plt.subplots(max(len(rows), 1), len(columns), figsize=(3.6 * len(columns), 3.0 * max(len(rows), 1)),
                             squeeze=False)
    order = sorted(dict.fromkeys(tab.get("variant", [])), key=lambda v: v != RAZOR)  # Razor first: C0
    colors = {v: f"C{i}" for i, v in enumerate(order)}
    if not rows:
        axes[0][0].text(0.5, 0.5, "no image errors in the CSV", ha="center", va="center",
                        transform=axes[0][0].transAxes)
    for r, (scene, (error, name)) in enumerate(rows):
        part = swept[swept.apply(_scene_label, axis=1) == scene]
        for c, knob in enumerate(columns):
            ax = axes[r][c]
            _panel(ax, part, knob, error, colors)
            ax.set_title(f"{scene}: {KNOBS[knob] if knob else 'every setting'}", fontsize=8)
            ax.set_xlabel("frame time (s, median)", fontsize=8)
            ax.set_ylabel(name, fontsize=8)
            ax.legend(fontsize=6)
    fig.suptitle("Accuracy against time, one knob at a time around the base (labels: the knob's value); "
                 f"error against one converged Razor reference per scene{busy_note(df)}", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    return []  # the paper gives no accuracy-versus-time numbers


def _equal_settings(part: pd.DataFrame, scene: str) -> str | None:
    """The base setting of both renderers: time ratio and errors."""
    base = part[part["setting"] == BASE].set_index("variant")
    if RAZOR not in base.index or len(base) < 2:
        return None
    r = base.loc[RAZOR]
    others = [f"{renderer(v)} {o[TIME]:.3g} s, HDR-FLIP {o['image_mean_flip']:.3g} "
              f"(Razor takes {r[TIME] / o[TIME]:.2f}x its time)" for v, o in base.drop(index=RAZOR).iterrows()]
    return (f"{scene}, equal settings (base): Razor {r[TIME]:.3g} s, HDR-FLIP {r['image_mean_flip']:.3g}; "
            + "; ".join(others) + ".")


def _equal_time(part: pd.DataFrame, scene: str) -> str | None:
    """The best error each renderer reaches within Razor's base frame time."""
    swept = part[part["setting"] != REFERENCE]
    base = swept[(swept["setting"] == BASE) & (swept["variant"] == RAZOR)]
    if base.empty or swept["variant"].nunique() < 2:
        return None
    budget = float(base[TIME].iloc[0])
    best = {v: analysis.best_within(p, TIME, "image_mean_flip", budget) for v, p in swept.groupby("variant")}
    texts = [f"{renderer(v)} {b['image_mean_flip']:.3g} ({b['setting']}, {b[TIME]:.3g} s)"
             if b is not None else f"{renderer(v)}: no setting that fast" for v, b in best.items()]
    line = f"{scene}, equal time (within Razor's base frame time, {budget:.3g} s), best HDR-FLIP: " + "; ".join(texts)
    if best.get(RAZOR) is not None:
        ratios = [f"{renderer(v)}/Razor {b['image_mean_flip'] / best[RAZOR]['image_mean_flip']:.2f}x"
                  for v, b in best.items() if v != RAZOR and b is not None]
        line += (" (error ratio " + ", ".join(ratios) + ")") if ratios else ""
    return line + "."


def _convergence_gap(part: pd.DataFrame, scene: str) -> str | None:
    """The other renderers' render of the reference setting against Razor's reference."""
    ref = part[(part["setting"] == REFERENCE) & (part["variant"] != RAZOR)]
    if ref.empty:
        return None
    texts = [f"{renderer(r['variant'])} HDR-FLIP {r['image_mean_flip']:.3g}, relative RMSE "
             f"{r['image_relative_rmse']:.3g}" for _, r in ref.iterrows()]
    return (f"{scene}, converged gap (the reference setting rendered by the other renderer, against "
            f"Razor's reference): " + "; ".join(texts) + ": errors below this do not say which renderer is closer.")


def _knob_costs(part: pd.DataFrame, scene: str) -> list[str]:
    """Per renderer, each knob from its coarsest to its finest value: error and time."""
    lines = []
    for variant, pts in part[part["setting"] != REFERENCE].groupby("variant", sort=False):
        steps = []
        for knob in KNOBS:
            sweep = _knob_points(pts, knob)
            sweep = sweep.iloc[::-1] if knob in SMALLER_IS_FINER else sweep
            if len(sweep) < 2:
                continue
            a, b = sweep.iloc[0], sweep.iloc[-1]
            change = b["image_mean_flip"] / a["image_mean_flip"] - 1
            what = "no change" if abs(change) < 0.01 else f"{change:+.0%}"
            steps.append(f"{knob} {a['value']:g}->{b['value']:g}: HDR-FLIP {a['image_mean_flip']:.3g}->"
                         f"{b['image_mean_flip']:.3g} ({what}) for {b[TIME] / a[TIME]:.2f}x the time")
        if steps:
            lines.append(f"{scene}, {renderer(variant)}, each knob from its coarsest to its finest value: "
                         + "; ".join(steps) + ".")
    return lines


def _phase_one_note(df: pd.DataFrame) -> list[str]:
    """Say so when phase one shaded nothing, i.e. the mp sweep did not sweep a shading rate."""
    ok = analysis.ok_rows(df)
    if "phase_one_vertices" in ok and len(ok) and (ok["phase_one_vertices"].fillna(0) == 0).all():
        return ["phase_one_vertices is 0 in every frame: these scenes have no texture or bump map, so the "
                "micropolygon sweep changed the level of detail only, not a shading rate."]
    return []


def notes(df: pd.DataFrame) -> list[str]:
    """Per scene: equal settings, equal time, the converged gap, each knob's cost; then the
    phase-one note."""
    tab = table(df)
    if tab.empty or "image_mean_flip" not in tab:
        return ["No image errors in the CSV (no reference image?)."]
    lines = []
    for _, part in tab.groupby(["scene", "scene_size"], dropna=False, sort=False):
        scene = _scene_label(part.iloc[0])
        lines += [x for x in (_equal_settings(part, scene), _equal_time(part, scene),
                              _convergence_gap(part, scene)) if x]
        lines += _knob_costs(part, scene)
    return lines + _phase_one_note(df)
