"""The paper's numbers and how one of ours is set beside one of them.

The numbers are facts of the paper (Djeu et al., "Razor", on a 2007 dual Xeon X5355, 8 cores,
2.66 GHz; see /work/shared/notes/anchors.md), not results of ours. A Comparison holds our
measured value, the conditions of both, and says in words whether we reproduce, beat or miss
the paper's number, marking plainly when the two were not measured alike.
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
}

RAYS_PER_PIXEL_COURTYARD64 = 72
TOLERANCE = 0.10  # within 10% of a point value counts as reproduced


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
        """reproduce / beat / miss / differ / no data, from the numbers alone."""
        if self.ours is None or math.isnan(self.ours):
            return "no data"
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
        """The verdict, marked indicative when the conditions differ."""
        v = self.verdict()
        return v if self.like_for_like or v == "no data" else f"{v} (indicative)"

    def sentence(self) -> str:
        """One sentence a reader can quote, with the caveats that qualify it."""
        v = self.verdict()
        if v == "no data":
            return (f"{self.quantity}: no measurement of ours under these conditions "
                    f"(paper: {self.paper_text()}, {self.paper_conditions}).")
        verb = {"reproduce": "reproduce", "beat": "beat", "miss": "miss",
                "differ": "differ from"}[v]
        text = (f"{self.quantity}: ours {fmt(self.ours, self.unit)} ({self.ours_conditions}) "
                f"vs the paper's {self.paper_text()} ({self.paper_conditions}), ratio "
                f"{self.ratio_text()}: we {verb} it")
        if not self.like_for_like:
            text += ", but only indicatively, as the conditions differ"
        text += "."
        if self.caveats:
            text += " " + " ".join(self.caveats)
        return text
