"""The energy check of one mission as a figure: H(t) and the fraction meeting Eq. 10.

Draws the report of :func:`safeswarm.evaluation.theory.energy_check`; :func:`log_ticks` chooses
the labelled ticks of its H axis.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

__all__ = ["energy_axis", "log_ticks", "plot_energy"]

#: The fewest and the most labelled ticks of a log H axis.
MIN_TICKS, MAX_TICKS = 3, 10
#: Multiples of each power of ten tried, in turn, as the labelled ticks of a log axis.
LOG_SUBS: tuple[tuple[int, ...], ...] = ((1, 2, 5), tuple(range(1, 10)))


def _ten_to(k: int) -> float:
    """10**k as the float nearest the exact power, parsed from its decimal (no libm pow)."""
    return float(f"1e{k}")


def log_ticks(lo: float, hi: float) -> np.ndarray | None:
    """Labelled ticks of a log axis over [lo, hi] (0 < lo <= hi), or None if it gets too few.

    The first of these that puts between :data:`MIN_TICKS` and :data:`MAX_TICKS` ticks inside
    [lo, hi]: 1, 2 and 5 times each power of ten; every integer 1..9 times each; the powers of
    ten themselves, every s-th with the least stride s that leaves at most :data:`MAX_TICKS`.
    None when [lo, hi] holds fewer than :data:`MIN_TICKS` of even the densest (H varies by less
    than about a factor of 3): a log axis shows nothing a linear one would not.
    """
    k0, k1 = math.floor(math.log10(lo)), math.floor(math.log10(hi))
    for subs in LOG_SUBS:
        ticks = np.array([m * _ten_to(k) for k in range(k0, k1 + 1) for m in subs])
        ticks = ticks[(ticks >= lo) & (ticks <= hi)]
        if MIN_TICKS <= ticks.size <= MAX_TICKS:
            return ticks
    powers = list(range(math.ceil(math.log10(lo)), k1 + 1))
    powers = powers[:: max(1, math.ceil(len(powers) / MAX_TICKS))]
    return np.array([_ten_to(k) for k in powers]) if len(powers) >= MIN_TICKS else None


def energy_axis(ax: Axes, h: np.ndarray) -> str:
    """Scale and ticks of the y axis of H values ``h``; returns the scale, "log" or "linear".

    Log, labelled in plain numbers at :func:`log_ticks` of the range of the positive values;
    linear, with matplotlib's ticks, where those are None or H has no positive value.
    """
    positive = h[np.isfinite(h) & (h > 0)]
    ticks = log_ticks(float(positive.min()), float(positive.max())) if positive.size else None
    if ticks is None:
        ax.set_yscale("linear")
        return "linear"
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(FixedLocator(ticks.tolist()))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    return "log"


def plot_energy(rep: xr.Dataset, title: str | None = None) -> Figure:
    """H(t) (edge additions marked) and the fraction of vessels meeting Eq. 10 over time.

    H on the axis of :func:`energy_axis`: log with 3 to 10 labelled ticks where the range of
    H allows, else linear (its label says which). ``title`` names the mission and setting
    (default: "energy check: <filter>").
    """
    hours = (rep["time"].values - rep["time"].values[0]) / 3600.0
    h = rep["H"].values
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    scale = energy_axis(ax1, h)
    ax1.plot(hours, h, color="k", lw=1.2, label="H (tension energy)")
    jumps = rep["edges_added"].values > 0
    ax1.scatter(  # Okabe-Ito vermillion
        hours[jumps], h[jumps], color="#D55E00", s=14, zorder=3, label="edge added"
    )
    ax1.set_ylabel(f"H [-] ({scale} scale)")
    ax1.grid(which="major", alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.plot(hours, rep["fraction_holds"].values, color="#0072B2", lw=1.0)  # Okabe-Ito blue
    ax2.set(
        ylim=(-0.02, 1.02),
        xlabel="time [h]",
        ylabel="fraction meeting Eq. 10",
        title=f"overall {rep.attrs['fraction_holds']:.1%} of vessel-steps; implication "
        f"held in {rep.attrs['fraction_implication_ok']:.2%} (consistency check)",
    )
    fig.suptitle(title if title is not None else f"energy check: {rep.attrs.get('filter', '')}")
    return fig
