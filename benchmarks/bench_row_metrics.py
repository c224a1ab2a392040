"""Cost of a row's metrics on the Table I study's own trajectories: the notebooks' against ours.

Runs the first ``--missions`` missions of a committed study (default ``paper/study.toml``: the
synthetic Gulf, N = 30, 144 h, B/RC/LISIC x HC-HC/FC-HC) with ``save_trajectories``, then
times on every trajectory, in this process, each metric of the row
(:func:`safeswarm.evaluation.row.result_row`): ``metrics.evaluate`` (ours),
``paper_code.evaluate_paper_code`` (the original notebooks' definitions) and
``theory.energy_check``. Each is the best of ``--repeat`` runs (CPU time of this process);
the totals over the trajectories and the ratio of the notebooks' metrics to ``evaluate``
are printed (the performance issue's target: at most 1).

    python benchmarks/bench_row_metrics.py [--spec paper/study.toml] [--missions 4]
                                           [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from safeswarm.evaluation.metrics import evaluate
from safeswarm.evaluation.paper_code import evaluate_paper_code
from safeswarm.evaluation.theory import energy_check
from safeswarm.experiment import Run, SerialExecutor, load_spec, run_study
from safeswarm.trajectory import trajectory_params

ROOT = Path(__file__).resolve().parent.parent


def _best_cpu(fn, args: tuple, repeat: int) -> float:
    """The least CPU time [s] of ``repeat`` calls ``fn(*args)``."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "paper" / "study.toml"))
    parser.add_argument("--missions", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if args.missions < 1 or args.repeat < 1:
        parser.error("--missions and --repeat must be at least 1")
    spec = replace(load_spec(args.spec), n_missions=args.missions, save_trajectories=True)
    with tempfile.TemporaryDirectory() as out:
        run_study(spec, out, executor=SerialExecutor(), progress=False)
        run = Run.open(out)
        results = run.results
        trajectories = [
            run.trajectory(int(row.mission), row.setting, row.filter)
            for row in results.itertuples()
        ]
        totals = {"evaluate": 0.0, "evaluate_paper_code": 0.0, "energy_check": 0.0}
        for traj in trajectories:
            traj = traj.load()
            params = trajectory_params(traj)
            for name, fn in (
                ("evaluate", evaluate),
                ("evaluate_paper_code", evaluate_paper_code),
                ("energy_check", energy_check),
            ):
                totals[name] += _best_cpu(fn, (traj, params), args.repeat)
    n = len(trajectories)
    print(f"spec {args.spec}: {args.missions} missions, {n} trajectories; best of {args.repeat}")
    for name, total in totals.items():
        print(f"{name:>20}: {total:7.3f} CPU-s in all, {1000 * total / n:7.2f} ms a trajectory")
    ratio = totals["evaluate_paper_code"] / totals["evaluate"]
    print(f"notebooks' metrics / evaluate: {ratio:.2f} (target <= 1)")


if __name__ == "__main__":
    main()
