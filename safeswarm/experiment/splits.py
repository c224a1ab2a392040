"""Training and test missions: the ``[split]`` of a study spec, fixed by seed before any run.

A designer tunes a layer on some missions and confirms it on others that the search never
saw. The split assigns each mission of a pool of ``train + test`` missions to one side::

    [split]
    train = 200            # missions the tuning may look at
    test = 400             # missions held out for the confirmation
    seed = 7               # optional; default: the study's seed
    only = "test"          # optional: run only this side's missions (default: the whole pool)

The test missions are the first ``test`` entries of a permutation of the pool drawn from
``numpy.random.default_rng([seed, 0, SPLIT_STREAM])``: stream :data:`SPLIT_STREAM` of the
study's seed, which no mission draw uses (mission i draws its sample from
``default_rng([seed, i, 0])``, its forecast from stream 1 and its faults from stream 2,
:mod:`~safeswarm.experiment.mission_run`), so a split changes no mission. The side of pool
mission i depends on ``train``, ``test`` and the seed only, never on ``only``.

A study restricted to one side runs that side's missions in pool order, numbered
``0..count-1`` in its results (the run directory's missions, the ``mission`` column and
the hypotheses' ``n_missions`` count them); mission k of such a study is pool mission
:meth:`MissionSplit.pool_index` ``(k)``, sampled (or read from the missions file), simulated
and faulted exactly as pool mission i is in any study of the same spec.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, Literal

import numpy as np

from safeswarm.errors import StudyError
from safeswarm.experiment.spec_tables import checked_table, expect, is_int, shown

__all__ = ["SIDES", "SPLIT_STREAM", "MissionSplit", "Side", "mission_split"]

#: A side of the split.
Side = Literal["train", "test"]
#: The sides, in the order of :data:`Side`.
SIDES: tuple[Side, ...] = typing.get_args(Side)
#: Stream of the split's permutation: ``default_rng([seed, 0, SPLIT_STREAM])`` (the streams
#: 0, 1 and 2 of a mission are its sample, its forecast and its faults).
SPLIT_STREAM = 3


@lru_cache(maxsize=32)
def _sides(train: int, test: int, seed: int) -> tuple[Side, ...]:
    """The side of each pool mission (module docstring)."""
    order = np.random.default_rng([seed, 0, SPLIT_STREAM]).permutation(train + test)
    is_test = np.zeros(train + test, dtype=bool)
    is_test[order[:test]] = True
    return tuple("test" if t else "train" for t in is_test)


@lru_cache(maxsize=32)
def _indices(train: int, test: int, seed: int, side: Side | None) -> tuple[int, ...]:
    return tuple(i for i, s in enumerate(_sides(train, test, seed)) if side in (None, s))


@dataclass(frozen=True)
class MissionSplit:
    """The ``[split]`` table: the pool's sides, and the side a study runs (module docstring).

    Parameters
    ----------
    train, test : int
        Number of training and test missions, >= 1 each; the pool is their sum.
    seed : int or None
        Seed of the split (>= 0); None: the study's seed.
    only : {"train", "test"} or None
        Run only that side's missions; None: the whole pool.
    """

    train: int
    test: int
    seed: int | None = None
    only: Side | None = None

    def __post_init__(self) -> None:
        for key in ("train", "test"):
            value = getattr(self, key)
            expect(is_int(value), f"split.{key}", "an integer", value)
            if value < 1:
                raise StudyError(f"split.{key}: must be at least 1 mission, got {value!r}")
        if self.seed is not None:
            expect(is_int(self.seed), "split.seed", "an integer", self.seed)
            if self.seed < 0:
                raise StudyError(f"split.seed: must be a non-negative integer, got {self.seed!r}")
        if self.only is not None and self.only not in SIDES:
            raise StudyError(f"split.only: expected one of {list(SIDES)}, got {shown(self.only)}")

    @property
    def size(self) -> int:
        """Number of missions of the pool: ``train + test``."""
        return self.train + self.test

    def count(self) -> int:
        """Number of missions a study with this split runs: its side's, else the pool's."""
        return {None: self.size, "train": self.train, "test": self.test}[self.only]

    def sides(self, study_seed: int) -> tuple[Side, ...]:
        """The side of every pool mission, in pool order (``study_seed``: the spec's seed)."""
        return _sides(self.train, self.test, self._seed(study_seed))

    def indices(self, side: Side | None, study_seed: int) -> tuple[int, ...]:
        """Pool indices of ``side``'s missions in increasing order (None: the whole pool)."""
        return _indices(self.train, self.test, self._seed(study_seed), side)

    def _seed(self, study_seed: int) -> int:
        return study_seed if self.seed is None else self.seed

    def pool_index(self, index: int, study_seed: int) -> int:
        """The pool mission that mission ``index`` of the study is (``only``'s side, else i)."""
        if self.only is None:
            return index
        return self.indices(self.only, study_seed)[index]

    def to_dict(self) -> dict[str, Any]:
        """The ``[split]`` table (None entries left out); the inverse of :func:`mission_split`."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: v for k, v in d.items() if v is not None}


_KEYS = [f.name for f in fields(MissionSplit)]


def mission_split(entry: Any) -> MissionSplit:
    """The :class:`MissionSplit` of a spec's ``[split]`` table.

    Raises
    ------
    StudyError
        Not a table, unknown or missing keys, or a refused value, naming ``split.<key>``.
    """
    return MissionSplit(**checked_table(entry, "split", _KEYS, ("train", "test")))
