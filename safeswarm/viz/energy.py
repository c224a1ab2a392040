"""The energy check of one mission as a figure: H(t) and the fraction meeting Eq. 10.

Draws the report of :func:`safeswarm.evaluation.theory.energy_check`.
"""

from __future__ import annotations

import xarray as xr
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

__all__ = ["plot_energy"]


def plot_energy(rep: xr.Dataset, title: str | None = None) -> Figure:
    """H(t) (edge additions marked) and the fraction of vessels meeting Eq. 10 over time.

    H on a log axis labelled at 1, 2 and 5 times each power of ten; ``title`` names the
    mission and setting (default: "energy check: <filter>").
    """
    hours = (rep["time"].values - rep["time"].values[0]) / 3600.0
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogy(hours, rep["H"].values, color="k", lw=1.2, label="H (tension energy)")
    jumps = rep["edges_added"].values > 0
    ax1.scatter(  # Okabe-Ito vermillion
        hours[jumps], rep["H"].values[jumps], color="#D55E00", s=14, zorder=3, label="edge added"
    )
    ax1.set_ylabel("H [-]")
    ax1.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax1.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax1.yaxis.set_minor_formatter(NullFormatter())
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
