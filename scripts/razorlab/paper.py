"""The paper's numbers and how one of ours is set beside one of them.

The numbers are facts of the paper (Djeu et al., "Razor", on a 2007 dual Xeon X5355, 8 cores,
2.66 GHz; see /work/shared/notes/anchors.md), not results of ours. A Comparison holds our
measured value, the conditions of both, and says in words whether we reproduce, beat or miss
the paper's number, marking plainly when the two were not measured alike. Two kinds of number
get no such score, and say why (one way for every experiment: the Comparison's `kind` and
`flag`): a model's projection (kind=PROJECTION), and a measurement that cannot be what it
claims (flag, e.g. superlinear_flag: a parallel efficiency above 1 is timing noise, not scaling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

PAPER_MACHINE = "2x Intel Xeon X5355 (2007), 8 cores, 2.66 GHz"
PAPER_CORES = 8

# Name -> (value or (low, high), unit, conditions, where in the paper).
ANCHORS: dict[str, dict] = {
    "speedup_8_cores_balanced_high": {
        "value": (6.21, 7.17), "unit": "x",
        "conditions": "8 cores, balanced and high quality (Figure 10)",
        "source": "Section 5.6, Figure 10",
    },
    "rays_per_s_1_core_courtyard64": {
        "value": 1.3e6, "unit": "rays/s",
        "conditions": "Courtyard64, 1024x1024, 72 rays/pixel, one core",
        "source": "Section 5.1",
    },
    "rays_per_s_8_cores_courtyard64": {
        "value": 9.1e6, "unit": "rays/s",
        "conditions": "Courtyard64, 1024x1024, 72 rays/pixel, eight cores",
        "source": "Section 5.1, footnote 2",
    },
    "courtyard64_base_patches": {
        "value": 605e3, "unit": "patches",
        "conditions": "Courtyard64 (Figure 6)",
        "source": "Section 5.1, Figure 6",
    },
    "courtyard64_micropolygons": {
        "value": 24e6, "unit": "micropolygons",
        "conditions": "Courtyard64 at 1024x1024, counted on one core (Figure 6)",
        "source": "Section 5.1, Figure 6",
    },
    "batch_speedup_vs_mental_ray": {
        "value": (3.6, 7.3), "unit": "x",
        "conditions": "1024x1024, 16x supersampling, 96 shadow rays/pixel/light, two lights, two threads, "
                      "Courtyard and Forest, vs Mental Ray (Figure 7)",
        "source": "Section 5.2, Figure 7",
    },
    "issue6_razor_over_embree_trace_rays": {
        "value": 0.5, "unit": "x",
        "conditions": "issue 6 target (not a paper number): Razor's trace-only rays/s at least 0.5x "
                      "Embree's on the same rays",
        "source": "issue 6 targets",
    },
}

# Figure 9, as uniform / adaptive ratios of the paper's own pairs (92 s vs 139 s, 247 MB vs
# 3,694 MB, 39,081 vs 298,377 L2 miss events).
ANCHORS.update({
    "figure9_time_ratio": {
        "value": 139 / 92, "unit": "x",
        "conditions": "shadow-wall scene, uniform / adaptive LOD frame time (139 s / 92 s)",
        "source": "Section 5.4, Figure 9",
    },
    "figure9_memory_ratio": {
        "value": 3694 / 247, "unit": "x",
        "conditions": "shadow-wall scene, uniform / adaptive LOD memory (3,694 MB / 247 MB)",
        "source": "Section 5.4, Figure 9",
    },
    "figure9_l2_miss_ratio": {
        "value": 298377 / 39081, "unit": "x",
        "conditions": "shadow-wall scene, uniform / adaptive LOD L2 miss events (298,377 / 39,081)",
        "source": "Section 5.4, Figure 9",
    },
})

RAYS_PER_PIXEL_COURTYARD64 = 72
TOLERANCE = 0.10  # within 10% of a point value counts as reproduced

MEASURED = "measured"      # a number our runs measured: scored against the paper's
PROJECTION = "projection"  # a number a model computed from them: labelled, never scored
NOISE = "noise"            # the verdict of a measurement flagged as unscoreable


def superlinear_flag(speedup: float, threads: int) -> str:
    """Why a speedup cannot be scored ('' when it can): above its thread count (efficiency above
    1) it says more about timing noise on a shared machine than about scaling, since no thread
    can do more than its share of one frame's work here."""
    if threads < 2 or speedup is None or math.isnan(speedup) or speedup <= threads:
        return ""
    return (f"efficiency {speedup / threads:.2f} above 1 ({threads}-thread speedup "
            f"{speedup:.2f}x > {threads}): timing noise, not scaling")


def anchor(name: str) -> dict:
    """One paper number by name (KeyError lists the known names)."""
    if name not in ANCHORS:
        raise KeyError(f"no paper number {name!r} (known: {sorted(ANCHORS)})")
    return ANCHORS[name]


def fmt(value: float, unit: str = "") -> str:
    """A number as a reader wants it: 1.3M rays/s, 6.21x, 605K patches."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    mag = abs(value)
    if mag >= 1e6:
        text = f"{value / 1e6:.3g}M"
    elif mag >= 1e4:
        text = f"{value / 1e3:.3g}K"
    else:
        text = f"{value:.3g}"
    if unit == "x":
        return f"{text}x"
    return f"{text} {unit}".strip()


@dataclass
class Comparison:
    """Our value beside the paper's.

    sense: "higher" (more is better: speedup, rays/s), "lower" (less is better: time, memory)
    or "match" (a count that should agree: base patches). like_for_like is False whenever the
    conditions differ (fewer cores, smaller scene, other resolution); the verdict is then
    labelled indicative and the caveats say why.
    """

    quantity: str
    paper: float | tuple[float, float]
    ours: float
    unit: str
    sense: str
    ours_conditions: str
    paper_conditions: str
    source: str
    like_for_like: bool = True
    caveats: list[str] = field(default_factory=list)
    scale: str = ""       # where ours was measured: scene and --size, resolution, preset
    kind: str = MEASURED  # PROJECTION: a model's number, never scored as a measurement
    flag: str = ""        # why this measurement cannot be scored (superlinear_flag, ...)

    def scored(self) -> bool:
        """Whether the numbers may be scored: a measurement, not flagged."""
        return self.kind == MEASURED and not self.flag

    def _range(self) -> tuple[float, float]:
        if isinstance(self.paper, tuple):
            return self.paper
        return (self.paper, self.paper)

    def ratio(self) -> tuple[float, float]:
        """ours / paper; for a paper range, (ours / high, ours / low)."""
        lo, hi = self._range()
        if self.ours is None or math.isnan(self.ours) or lo == 0 or hi == 0:
            return (math.nan, math.nan)
        return (self.ours / hi, self.ours / lo)

    def ratio_text(self) -> str:
        """The ratio as text: '0.93x' or '0.87x-1.00x' for a range."""
        r_lo, r_hi = self.ratio()
        if math.isnan(r_lo):
            return "n/a"
        return f"{r_lo:.2f}x" if math.isclose(r_lo, r_hi) else f"{r_lo:.2f}x-{r_hi:.2f}x"

    def paper_text(self) -> str:
        """The paper's value as text (a range as low-high)."""
        lo, hi = self._range()
        if lo == hi:
            return fmt(lo, self.unit)
        return f"{fmt(lo)}-{fmt(hi, self.unit)}"

    def verdict(self) -> str:
        """reproduce / beat / miss / differ from the numbers; no data, projection or noise where
        they may not be scored."""
        if self.ours is None or math.isnan(self.ours):
            return "no data"
        if self.kind == PROJECTION:
            return PROJECTION
        if self.flag:
            return NOISE
        lo, hi = self._range()
        if lo == hi:
            lo, hi = lo * (1 - TOLERANCE), hi * (1 + TOLERANCE)
        if lo <= self.ours <= hi:
            return "reproduce"
        above = self.ours > hi
        if self.sense == "match":
            return "differ"
        better = above if self.sense == "higher" else not above
        return "beat" if better else "miss"

    def verdict_text(self) -> str:
        """The verdict, marked indicative when the conditions differ; an unscored one says why."""
        v = self.verdict()
        if v == PROJECTION:
            return f"{v}, not scored" + (f" (rests on a noisy point: {self.flag})" if self.flag else "")
        if v == NOISE:
            return f"{v}, not scored ({self.flag})"
        return v if self.like_for_like or v == "no data" else f"{v} (indicative)"

    def _ours_text(self) -> str:
        """Our value with its conditions and the scale it was measured at."""
        where = "; ".join(x for x in (self.ours_conditions, self.scale and f"at {self.scale}") if x)
        return f"{fmt(self.ours, self.unit)} ({where})" if where else fmt(self.ours, self.unit)

    def _unscored_sentence(self, v: str) -> str:
        """The sentence of a projection or a flagged measurement: the numbers, no score."""
        what = "projected" if v == PROJECTION else "measured"
        why = ("a model's projection is not a measurement, so it is not scored"
               if v == PROJECTION else f"not scored: {self.flag}")
        if v == PROJECTION and self.flag:
            why += f" (and it rests on a flagged point: {self.flag})"
        return (f"{self.quantity}: ours {what} {self._ours_text()} beside the paper's "
                f"{self.paper_text()} ({self.paper_conditions}), ratio {self.ratio_text()}: {why}.")

    def sentence(self) -> str:
        """One sentence a reader can quote, with the caveats that qualify it."""
        v = self.verdict()
        if v == "no data":
            return (f"{self.quantity}: no measurement of ours under these conditions "
                    f"(paper: {self.paper_text()}, {self.paper_conditions}).")
        if v in (PROJECTION, NOISE):
            text = self._unscored_sentence(v)
            return text + (" " + " ".join(self.caveats) if self.caveats else "")
        verb = {"reproduce": "reproduce", "beat": "beat", "miss": "miss",
                "differ": "differ from"}[v]
        text = (f"{self.quantity}: ours {self._ours_text()} "
                f"vs the paper's {self.paper_text()} ({self.paper_conditions}), ratio "
                f"{self.ratio_text()}: we {verb} it")
        if not self.like_for_like:
            text += ", but only indicatively, as the conditions differ"
        text += "."
        if self.caveats:
            text += " " + " ".join(self.caveats)
        return text

# Figure 8 / Section 4.2.2: the hierarchical build's tree against the tree built from all geometry
# (the paper gives no number: "extremely close"; 1.0 within the tolerance stands for it).
ANCHORS.update({
    "figure8_hier_tree_quality": {
        "value": 1.0, "unit": "x",
        "conditions": "hierarchical / all-geometry kD-tree efficiency, 'extremely close' (no number given)",
        "source": "Section 4.2.2, Section 5.3, Figure 8",
    },
})

# Section 5.5: Forest at "high" (micropolygons of at most 2 pixels, 8 samples per pixel) on a
# 1024x1024 image: phase one shades 7.9M microvertices, slightly fewer than the 8M hits a
# conventional ray tracer would shade.
ANCHORS.update({
    # "Rendering times at 1024x1024 take significantly less time per pixel than the 512x512
    # images": a direction, not a number, so the range is everything below 1.
    "time_per_pixel_1024_over_512": {
        "value": (0.0, 1.0), "unit": "x",
        "conditions": "frame time per pixel at 1024x1024 over 512x512, every scene and configuration of Figure 6",
        "source": "Section 5.1, Figure 6",
    },
    "forest_high_microvertices_shaded": {
        "value": 7.9e6, "unit": "microvertices",
        "conditions": "Forest, high quality (2-pixel micropolygons, 8 spp), 1024x1024, one core (Figure 6)",
        "source": "Section 5.5, Figure 6",
    },
    "forest_high_microvertices_per_camera_sample": {
        "value": 7.9e6 / (8 * 1024 * 1024), "unit": "x",
        "conditions": "phase-one microvertices per camera sample, Forest high 1024x1024 (7.9M / 8.4M)",
        "source": "Section 5.5",
    },
})

# Issue 18's targets for --target-error (not paper numbers): the measured error within 1.5x of
# the requested on 90% of runs; at equal measured error no slower than the fixed-spp sweep
# (a point value of 1: within the tolerance is "no slower" within timing noise, below it faster).
ANCHORS.update({
    "issue18_target_error_within_band": {
        "value": (0.9, 1.0), "unit": "",
        "conditions": "issue 18 target (not a paper number): measured relmse within 1.5x of the requested "
                      "on at least 90% of runs, across scenes and renderers",
        "source": "issue 18 targets",
    },
    "issue18_target_error_over_fixed": {
        "value": 1.0, "unit": "x",
        "conditions": "issue 18 target (not a paper number): at equal measured error, --target-error no "
                      "slower than the fixed-spp sweep of that scene",
        "source": "issue 18 targets",
    },
})
