"""Draw the designer's pool of missions (pool.toml) once into missions.json.

Mission k is the world's mission k of the pool's seed, drawn exactly as ``safeswarm compare``
draws it for a study of pool.toml (the same world, fleet size, duration and HJ settings), so
a study that reads missions.json with the same seed flies the same missions and the same truth
as one that samples them. The missions are drawn on two processes and written in pool order.

    python paper/designer/sample_missions.py [--workers 2]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from functools import lru_cache, partial
from pathlib import Path

from tqdm import tqdm

from safeswarm.experiment import StudySpec, World, build_world, load_spec
from safeswarm.experiment.builders import hj_settings
from safeswarm.missions import Mission, save_missions

HERE = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def _world(spec_path: Path) -> tuple[StudySpec, World]:
    """The spec at ``spec_path`` and its world, built once per process (the sampler with it)."""
    spec = load_spec(spec_path)
    return spec, build_world(spec)


def _draw(index: int, spec_path: Path) -> Mission:
    """Pool mission ``index`` of the spec at ``spec_path``."""
    spec, world = _world(spec_path)
    sample = world.sample(index, spec.seed, spec.n_agents, spec.duration, hj_settings(spec, world))
    return sample.mission


def main() -> None:
    """Sample the pool's missions and write them (command-line entry)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--spec", type=Path, default=HERE / "pool.toml")
    parser.add_argument("--out", type=Path, default=HERE / "missions.json")
    args = parser.parse_args()
    spec = load_spec(args.spec)
    with ProcessPoolExecutor(args.workers) as pool:
        missions = list(
            tqdm(
                pool.map(partial(_draw, spec_path=args.spec), range(spec.n_missions)),
                total=spec.n_missions,
                unit="mission",
                desc="sampling",
            )
        )
    print(f"wrote {len(missions)} missions to {save_missions(missions, args.out)}")


if __name__ == "__main__":
    main()
