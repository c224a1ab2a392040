"""Write paper/fleet_size's table, figure, README and discussion from its four runs.

The four studies n010/, n030/, n100/ and n300/ differ only in the fleet (their study.toml).
Per setting, fleet size and layer, `summary.csv` holds the collision and disconnection rates
with their Wilson 95 % intervals, the means of lambda2 min, the isolated platform metric,
d_min(T) and the reached fraction, and the filters' time per control step (the fleet's, and
per vessel). `discussion.md` is rendered from `summary.csv` alone, so every number in it is
the table's; a test renders it again and compares.

    python paper/fleet_size/write_report.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullFormatter

from safeswarm.analysis.stats import wilson_interval
from safeswarm.experiment import Run, summary
from safeswarm.viz import save_figure
from safeswarm.viz.style import OKABE_ITO

HERE = Path(__file__).resolve().parent
SIZES = (10, 30, 100, 300)
LAYERS = {
    "passthrough": "B",
    "lisic": "LISIC",
    "cbf": "CBF-QP",
    "dcbf": "decentralised CBF-QP",
    "gated_rho3": "gated (rho = 3)",
}
SETTINGS = {"hc-hc": "HC-HC", "fc-hc": "FC-HC"}
#: summary.csv's columns after (setting, n_agents, filter).
MEANS = {
    "lambda2_min_mean": "lambda2_min",
    "ipm_mean": "ipm",
    "dmin_target_km_mean": "dmin_target_km",
    "reached_fraction_mean": "reached_fraction",
    "filter_ms_per_step_mean": "ms_per_step",
}


def run_dir(n: int) -> Path:
    """The run directory of the study of ``n`` vessels."""
    return HERE / f"n{n:03d}" / "run"


def load() -> pd.DataFrame:
    """Every row of the four runs; ValueError naming a run that is missing or unfinished.

    A mission the sampler could not draw has rows with its error and no fleet (``n_agents``
    missing); they are kept (the table counts them as failed) under the run's fleet size.
    """
    frames = []
    for n in SIZES:
        run = Run.open(run_dir(n))
        rows = run.results
        want = run.spec.n_missions * len(run.spec.settings) * len(run.spec.filters)
        sizes = set(rows["n_agents"].dropna())
        if len(rows) != want or sizes != {n}:
            raise ValueError(f"{run_dir(n)}: {len(rows)} rows of {want}, or not {n} vessels")
        frames.append(rows.assign(n_agents=rows["n_agents"].fillna(n)))
    return pd.concat(frames, ignore_index=True)


def size_table(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (setting, n_agents, filter): rates with Wilson 95 % intervals and means.

    Rates are k / n over the successful runs (:func:`safeswarm.experiment.summary`);
    ``*_lo``, ``*_hi`` the Wilson score interval of k / n. ``isolated_share`` = IPM / N, the
    time-averaged share of the fleet with no link (IPM counts vessels), with the normal 95 %
    interval of the mean IPM (mean +- 1.96 s / sqrt(n), clipped at 0) divided by N.
    ``ms_per_vessel_step`` is the filter's time per control step divided by N.
    """
    out = []
    for n, rows in results.groupby("n_agents", sort=True):
        s = summary(rows)
        for _, r in s.iterrows():
            entry = {
                "setting": r["setting"],
                "n_agents": int(n),
                "filter": r["filter"],
                "n_missions": int(r["n_missions"]),
                "n_failed": int(r["n_failed"]),
            }
            for metric in ("collision", "disconnection"):
                rate = float(r[f"{metric}_rate"])
                k = round(rate * entry["n_missions"])
                lo, hi = wilson_interval(k, entry["n_missions"])
                entry |= {f"{metric}_rate": rate, f"{metric}_lo": lo, f"{metric}_hi": hi}
            entry |= {new: float(r[old]) for old, new in MEANS.items()}
            half = 1.96 * float(r["ipm_sem"])  # normal 95 % interval of the mean IPM
            entry |= {"isolated_share": entry["ipm"] / n,
                      "isolated_share_lo": max(entry["ipm"] - half, 0.0) / n,
                      "isolated_share_hi": (entry["ipm"] + half) / n}  # fmt: skip
            entry["ms_per_vessel_step"] = entry["ms_per_step"] / entry["n_agents"]
            out.append(entry)
    table = pd.DataFrame(out)
    order = {k: i for i, k in enumerate(LAYERS)}
    table["_s"] = table["setting"].map({k: i for i, k in enumerate(SETTINGS)})
    table["_f"] = table["filter"].map(order)
    return (table.sort_values(["_s", "_f", "n_agents"]).drop(columns=["_s", "_f"])
            .reset_index(drop=True))  # fmt: skip


def growth_exponent(n: np.ndarray, ms: np.ndarray) -> float:
    """Least-squares slope a of log(ms) = a log(N) + b: the time per step grows as N^a."""
    return float(np.polyfit(np.log(n), np.log(ms), 1)[0])


def figure(table: pd.DataFrame) -> Figure:
    """Rates (with intervals), lambda2 min, IPM and time per step against N, per setting."""
    panels = (
        ("collision_rate", "collision rate", True),
        ("disconnection_rate", "disconnection rate", True),
        ("lambda2_min", "mean lambda2 min (v: a mean of 0)", False),
        ("isolated_share", "share of vessels isolated (IPM / N)", True),
        ("ms_per_step", "filter time per step [ms]", False),
    )
    fig = Figure(figsize=(17, 6.6), layout="constrained")
    axes = fig.subplots(len(SETTINGS), len(panels), squeeze=False)
    positive = table.loc[table["lambda2_min"] > 0, "lambda2_min"]
    floor = 0.5 * float(positive.min()) if len(positive) else 1e-3  # where a 0 is drawn
    for row, setting in enumerate(SETTINGS):
        rows = table[table["setting"] == setting]
        for col, (key, label, rate) in enumerate(panels):
            ax = axes[row, col]
            for i, (layer, name) in enumerate(LAYERS.items()):
                r = rows[rows["filter"] == layer]
                x = r["n_agents"].to_numpy() * (1.0 + 0.04 * (i - 2))  # dodge the intervals
                y = r[key].to_numpy()
                if key == "lambda2_min":  # log axis: a mean of 0 (all disconnected) at the floor
                    zero = y <= 0
                    y = np.where(zero, floor, y)
                    ax.plot(x[zero], y[zero], "v", ms=7, color=OKABE_ITO[i])
                if rate:
                    stem = key.removesuffix("_rate")
                    err = np.vstack([y - r[f"{stem}_lo"], r[f"{stem}_hi"] - y])
                    ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=2, lw=1.2,
                                color=OKABE_ITO[i], label=name)  # fmt: skip
                else:
                    ax.plot(x, y, marker="o", ms=4, lw=1.2, color=OKABE_ITO[i], label=name)
            ax.set_xscale("log")
            ax.set_xticks(SIZES, [str(n) for n in SIZES])
            ax.minorticks_off()
            if key in ("ms_per_step", "lambda2_min"):  # both expected to move as powers of N
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                ax.yaxis.set_minor_formatter(NullFormatter())
            if key.endswith("_rate"):
                ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel("vessels N")
            ax.set_title(f"{SETTINGS[setting]}: {label}", fontsize=10)
            ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(LAYERS), fontsize=9)
    fig.suptitle("The layers against fleet size (100 missions per size; bars: Wilson 95 % "
                 "intervals)", fontsize=11)  # fmt: skip
    return fig


def _pct(x: float, digits: int = 0) -> str:
    return f"{100 * x:.{digits}f} %"


def _digits(metric: str) -> int:
    """Decimals of a percentage: rates of 100 missions are whole; shares of a fleet are not."""
    return 1 if metric == "isolated_share" else 0


def _value(r: pd.Series, metric: str) -> float:
    """A rate's value (``<metric>_rate``) or a share's (``<metric>``)."""
    return float(r[f"{metric}_rate"] if f"{metric}_rate" in r.index else r[metric])


def _interval(r: pd.Series, metric: str) -> str:
    d = _digits(metric)
    return (f"{_pct(_value(r, metric), d)} [{100 * r[f'{metric}_lo']:.{d}f}, "
            f"{100 * r[f'{metric}_hi']:.{d}f}]")  # fmt: skip


def _separated(a: pd.Series, b: pd.Series, metric: str) -> bool:
    """Whether the Wilson intervals of ``a`` and ``b`` do not overlap."""
    return a[f"{metric}_lo"] > b[f"{metric}_hi"] or b[f"{metric}_lo"] > a[f"{metric}_hi"]


def _change(rows: pd.DataFrame, metric: str) -> int:
    """+1 (-1) where ``metric`` at the largest fleet is resolved above (below) the smallest's.

    0 where their intervals overlap: no change the intervals resolve.
    """
    first, last = rows.iloc[0], rows.iloc[-1]
    if not _separated(first, last, metric):
        return 0
    return 1 if _value(last, metric) > _value(first, metric) else -1


def _rises(rows: pd.DataFrame, metric: str) -> bool:
    """Whether ``metric`` is higher at the largest fleet than at the smallest, resolved."""
    return _change(rows, metric) > 0


def _reading(rows: pd.DataFrame) -> str:
    """What a resolved rise in disconnections says, by the share of the fleet isolated."""
    if not _rises(rows, "disconnection"):
        return ""
    if _rises(rows, "isolated_share"):
        return " More fleets lose a link, and a larger share of each fleet is cut off."
    return (" More fleets lose a link while the share of the fleet cut off shows no resolved "
            "rise: consistent with a larger fleet having more links to lose rather than each "
            "vessel being kept worse.")  # fmt: skip


#: The columns compared by :func:`_same_as`.
_OUTCOMES = ("collision_rate", "disconnection_rate", "lambda2_min", "ipm", "dmin_target_km")


def _same_as(rows: pd.DataFrame, a: str, b: str) -> bool:
    """Whether layers ``a`` and ``b`` have the same outcomes at every size of ``rows``."""
    x = rows[rows["filter"] == a].sort_values("n_agents")[list(_OUTCOMES)].to_numpy()
    y = rows[rows["filter"] == b].sort_values("n_agents")[list(_OUTCOMES)].to_numpy()
    return x.shape == y.shape and bool(np.array_equal(x, y))


def _resolved(a: pd.Series, b: pd.Series) -> str:
    """The note "(resolved)" if the disconnection intervals of ``a`` and ``b`` do not overlap."""
    return " (resolved)" if _separated(a, b, "disconnection") else " (not resolved)"


def _trend(rows: pd.DataFrame, metric: str) -> str:
    """How a rate moves from the smallest to the largest fleet, and whether that is resolved."""
    first, last = rows.iloc[0], rows.iloc[-1]
    path = " -> ".join(_pct(_value(r, metric), _digits(metric)) for _, r in rows.iterrows())
    change = _change(rows, metric)
    if change == 0:
        verdict = "no change that the intervals resolve"
    else:
        verdict = "up" if change > 0 else "down"
        verdict += f" from {_interval(first, metric)} to {_interval(last, metric)}"
    return f"{path} ({verdict})"


def _means(rows: pd.DataFrame, key: str, fmt: str) -> str:
    return " -> ".join(format(v, fmt) for v in rows[key])


def render(table: pd.DataFrame) -> str:
    """The discussion: per setting and layer, what changes from N = 10 to N = 300."""
    sizes = " -> ".join(str(n) for n in SIZES)
    lines = [
        "# Fleet size: discussion",
        "",
        "Generated by `paper/fleet_size/write_report.py` from `summary.csv`; every number is "
        "the table's. An exploratory study (no hypotheses were declared): the intervals are "
        "Wilson 95 % intervals of each rate, not tests, and the sizes fly different missions, "
        "so across sizes only differences that the intervals resolve are read as changes. "
        f"Values are listed for N = {sizes}.",
        "",
        "By construction the fleet's density is the same at every size (the disk grows as "
        "sqrt(N)), so a larger fleet has more vessel pairs near each other (about N times as "
        "many pairs within a given distance) and a longer graph: its diameter in hops grows "
        "as sqrt(N). Two things follow without any layer acting. A rate of *any* collision or "
        "*any* lost link in the fleet rises with N at the same per-pair risk, and lambda2 of a "
        "geometric graph of fixed density falls roughly as 1 / N (the Fiedler value of a "
        "path or grid falls with the square of its diameter), so lambda2 min compares layers "
        "within a size, not across sizes.",
        "",
    ]
    for setting, label in SETTINGS.items():
        lines += [f"## {label}", ""]
        rows = table[table["setting"] == setting]
        for layer, name in LAYERS.items():
            r = rows[rows["filter"] == layer].sort_values("n_agents")
            failed = int(r["n_failed"].sum())
            lines.append(
                f"- **{name}**: disconnections {_trend(r, 'disconnection')}; collisions "
                f"{_trend(r, 'collision')}; share of the fleet isolated "
                f"{_trend(r, 'isolated_share')}; lambda2 min "
                f"{_means(r, 'lambda2_min', '.3f')} (N x lambda2 min "
                f"{_means(r.assign(s=r['lambda2_min'] * r['n_agents']), 's', '.2f')}); d_min(T) "
                f"{_means(r, 'dmin_target_km', '.1f')} km; vessels reaching the target "
                f"{_means(r, 'reached_fraction', '.2f')}"
                + (f"; {failed} failed run{'s' if failed > 1 else ''}" if failed else "")
                + "."
                + _reading(r)
            )
        same = _same_as(rows, "gated_rho3", "cbf")
        if same:
            lines.append(
                f"- In {label} the gated layer's rates, lambda2 min, IPM and d_min(T) equal the "
                "CBF-QP's at every size: the forecast is the truth, so the gate never hands "
                "the fleet to LISIC (only their times differ)."
            )
        lines += [""]
        at = rows[rows["n_agents"] == SIZES[-1]].set_index("filter")
        best = at["disconnection_rate"].idxmin()
        lines.append(
            f"At N = {SIZES[-1]} the fewest disconnections are {LAYERS[best]}'s, "
            f"{_interval(at.loc[best], 'disconnection')}; "
            + "; ".join(
                f"{LAYERS[k]} {_interval(at.loc[k], 'disconnection')}"
                + _resolved(at.loc[k], at.loc[best])
                for k in LAYERS
                if k != best
            )
            + ". Resolved: the two intervals do not overlap."
        )
        lines += [""]
    lines += ["## Time per control step", ""]
    for setting, label in SETTINGS.items():
        rows = table[table["setting"] == setting]
        parts = []
        for layer, name in LAYERS.items():
            r = rows[rows["filter"] == layer].sort_values("n_agents")
            a = growth_exponent(r["n_agents"].to_numpy(float), r["ms_per_step"].to_numpy())
            per = r["ms_per_vessel_step"]
            parts.append(
                f"{name} {_means(r, 'ms_per_step', '.3g')} ms (N^a with a = {a:.2f}; per "
                f"vessel {per.iloc[0]:.3g} -> {per.iloc[-1]:.3g} ms)"
            )
        lines.append(f"- {label}: " + "; ".join(parts) + ".")
    lines += [
        "",
        "The exponent is the least-squares slope of log(time) on log(N) over the four sizes; "
        "a layer whose time per vessel stays flat scales with its neighbours (the density is "
        "fixed, so each vessel has about as many neighbours at every size), one whose time per "
        "vessel grows scales with the fleet. Times were measured on 2 cores shared by two "
        "workers (the runs' rows).",
        "",
    ]
    return "\n".join(lines)


def _row_cells(r: pd.Series) -> list[str]:
    return [
        LAYERS[r["filter"]], str(r["n_agents"]), str(r["n_missions"]), str(r["n_failed"]),
        _interval(r, "collision"), _interval(r, "disconnection"),
        f"{r['lambda2_min']:.3f}", f"{r['ipm']:.3f}", _interval(r, "isolated_share"),
        f"{r['dmin_target_km']:.1f}",
        f"{r['reached_fraction']:.2f}", f"{r['ms_per_step']:.3g}",
        f"{r['ms_per_vessel_step']:.3g}",
    ]  # fmt: skip


def commits() -> dict[int, list[str]]:
    """Per size, the commits whose code made the run's rows (``provenance.json``).

    The commit the run began on, then each it was resumed on (``resumed_under``), shortened
    to 8 digits; ``["unrecorded"]`` for a run without provenance.
    """
    out = {}
    for n in SIZES:
        prov = Run.open(run_dir(n)).provenance
        if prov is None:
            out[n] = ["unrecorded"]
            continue
        resumed = [entry["commit"] for entry in prov.get("resumed_under", [])]
        out[n] = [c[:8] for c in (prov["commit"], *resumed)]
    return out


def _code_line(code: dict[int, list[str]]) -> str:
    """Which code made each run: its commit, or the commits a resumed run spans."""
    parts = []
    for n, made in code.items():
        if len(made) == 1:
            parts.append(f"`n{n:03d}` on {made[0]}")
        else:
            parts.append(f"`n{n:03d}` begun on {made[0]} and resumed on {', '.join(made[1:])}")
    return "Code (each run's `provenance.json`): " + "; ".join(parts) + "."


def readme(table: pd.DataFrame, code: dict[int, list[str]]) -> str:
    """The README: what ran and on which code, the table per setting, the figure, the rebuild.

    ``code``: :func:`commits`.
    """
    head = ["layer", "N", "missions", "failed", "collision % [95 %]",
            "disconnection % [95 %]", "lambda2 min", "IPM", "isolated % of N [95 %]",
            "d_min(T) km", "reached",
            "ms / step", "ms / vessel-step"]  # fmt: skip
    lines = [
        "# Fleet size: the layers at N = 10, 30, 100 and 300 vessels",
        "",
        "Generated by `python paper/fleet_size/write_report.py` from the runs "
        + ", ".join(f"`n{n:03d}/run`" for n in SIZES)
        + " (each `safeswarm compare --spec paper/fleet_size/nNNN/study.toml --out "
        "paper/fleet_size/nNNN/run --workers 2`). The Table I set-up with the original's "
        "sampler scaled to the fleet (the disk's radius as sqrt(N / 30) x 40 km, the draw cap "
        "as 100 N; see each study.toml), seed 11, 100 missions per size, both settings, five "
        "layers. Exploratory: no hypotheses. The discussion is `discussion.md`.",
        "",
        _code_line(code),
        "",
        "![The layers against fleet size](figures/fleet_size.png)",
        "",
    ]
    for setting, label in SETTINGS.items():
        rows = table[table["setting"] == setting]
        lines += [f"## {label}", "", "| " + " | ".join(head) + " |",
                  "|" + "|".join(" --- " for _ in head) + "|"]  # fmt: skip
        lines += ["| " + " | ".join(_row_cells(r)) + " |" for _, r in rows.iterrows()]
        lines += [""]
    lines += [
        "Rates over the successful runs with Wilson 95 % intervals; means over missions; "
        "time per step is the filter's, for the whole fleet, on 2 cores shared by two workers.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    """Write summary.csv, figures/fleet_size.png, README.md and discussion.md."""
    table = size_table(load())
    table.to_csv(HERE / "summary.csv", index=False)
    save_figure(figure(table), HERE / "figures" / "fleet_size.png")
    written = read_summary()
    (HERE / "README.md").write_text(readme(written, commits()))
    (HERE / "discussion.md").write_text(render(written))
    print(f"wrote {HERE / 'summary.csv'}, README.md, discussion.md, figures/fleet_size.png")


def read_summary(path: Path = HERE / "summary.csv") -> pd.DataFrame:
    """summary.csv as written (the discussion is rendered from the file, not the rows)."""
    return pd.read_csv(path)


if __name__ == "__main__":
    main()
