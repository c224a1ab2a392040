"""A layer that trusts the CBF-QP only while its forecast proves right (beyond the paper).

On the Table I set-up the CBF-QP dominates LISIC where the filters know the currents
(HC-HC: as few disconnections, fewer collisions, d_min(T) 0.3 km against 6.5 km) and loses
links where they do not (FC-HC: 35 % of missions disconnect against LISIC's 14 %), while
LISIC needs no forecast at all. This layer measures how wrong its forecast is as it goes,
with the drift observer of :mod:`safeswarm.filters.drift` (gain beta): per vessel, the
exponential average b_i of the innovations

    e_k,i = (q_k,i - q_{k-1},i) / dt_k - u_{k-1},i - v^(t_{k-1}, q_{k-1},i),

and from them the fleet's forecast error E_k = sqrt(mean_i |b_k,i|^2) [m/s]. Each step it
gives the CBF-QP's control while E_k <= ``threshold`` and LISIC's otherwise:

    u_k = CBF(obs, u_perf)     if E_k <= threshold (and before any innovation, E = 0),
    u_k = LISIC(obs, u_perf)   otherwise.

LISIC is called every step, so that its hysteresis edges follow the fleet while the CBF-QP
is trusted (its output is then discarded); the CBF-QP only while it is in charge (it keeps
no state that a step without it spoils: its pair list is rebuilt when a step needs a pair
outside it, its warm start is only OSQP's first guess). The guarantees are those of the
layer in charge at each step: after a switch that layer starts from the fleet as it finds
it.

Why the forecast error, and not the tension of the links, chooses: with an accurate forecast
the planner's controls bring the fleet to the target together and the CBF-QP's minimal
intervention costs little; with a wrong forecast (0.19 m/s RMS along the vessels in FC-HC,
about twice the thrust, ``paper/diagnosis/``) the planner's controls pull the vessels
apart, many links reach R_c together and the one-step QP runs out of thrust (its rows need
slack), while LISIC's potential has been pulling the fleet together long before. Correcting
the forecast does not help the QP (the ``drift_gain`` probe, ``paper/beyond/``).

``info`` is a :class:`GatedInfo`: the layer in charge, E_k, and the chosen layer's own
diagnostics. Faults that change what a filter sees (dropped links, stale positions) are
refused: the gate's error estimate is not modelled for them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.base import (
    FilterInfo,
    FilterOutput,
    Observation,
    SafetyFilter,
    check_inputs,
)
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.drift import DriftObserver
from safeswarm.filters.lisic import LISIC
from safeswarm.filters.optimising import checked_forecast

__all__ = ["ForecastGated", "GatedInfo", "forecast_error"]


@dataclass(frozen=True, eq=False)
class GatedInfo(FilterInfo):
    """Diagnostics of one :class:`ForecastGated` call.

    Attributes
    ----------
    layer : str
        The layer in charge this step: ``"cbf"`` or ``"lisic"``.
    forecast_error : float
        E_k [m/s], the fleet's RMS forecast-error estimate (0 before the first innovation).
    inner : FilterInfo or None
        The chosen layer's own ``info``.
    """

    layer: str
    forecast_error: float
    inner: FilterInfo | None


def forecast_error(bias: np.ndarray | None) -> float:
    """E = sqrt(mean_i |b_i|^2) [m/s] of per-vessel estimates b (N, 2); 0 for None."""
    if bias is None:
        return 0.0
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", bias, bias))))


class ForecastGated(SafetyFilter):
    """The CBF-QP while the measured forecast error is small, LISIC otherwise.

    Parameters
    ----------
    params : SwarmParams
        The fleet's parameters, for both layers (LISIC's rho from ``rho`` if given).
    threshold : float
        Largest fleet forecast error E [m/s] at which the CBF-QP stays in charge.
    gain : float
        beta in (0, 1] of the drift observer.
    rho : float or None
        LISIC's softmax offset (default ``params.rho``).
    thrust : {"blend", "full"}
        LISIC's thrust mode (see :class:`~safeswarm.filters.lisic.LISIC`).

    Notes
    -----
    The CBF-QP is :class:`~safeswarm.filters.cbf.CBFQP` with its defaults (it predicts with
    the forecast as it is). ``weight`` and ``status`` are the chosen layer's.

    Examples
    --------
    Three vessels with no thrust in a forecast of still water. At t = 0 no error has been
    measured (E = 0): the CBF-QP is in charge. By t = 600 s the fleet has drifted 120 m
    east, an unforecast current of 0.2 m/s, of which the drift observer (gain 0.5) takes
    in E = 0.5 x 0.2 = 0.1 m/s > 0.05 m/s: LISIC takes over, at full thrust.

    >>> import numpy as np
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import Observation
    >>> from safeswarm.filters.gated import ForecastGated
    >>> from safeswarm.ocean import UniformFlow
    >>> f = ForecastGated(SwarmParams())  # threshold 0.05 m/s, gain 0.5, U_max = 0.1 m/s
    >>> q0 = np.array([[0.0, 0.0], [4000.0, 0.0], [2000.0, 3000.0]])
    >>> obs = Observation(t=0.0, positions=q0, forecast=UniformFlow())
    >>> f.reset(obs)
    >>> out = f(obs, np.zeros((3, 2)))
    >>> out.info.layer, out.info.forecast_error
    ('cbf', 0.0)
    >>> obs = Observation(t=600.0, positions=q0 + [120.0, 0.0], forecast=UniformFlow())
    >>> out = f(obs, np.zeros((3, 2)))
    >>> out.info.layer, round(out.info.forecast_error, 6)
    ('lisic', 0.1)
    >>> np.round(np.linalg.norm(out.u, axis=1), 6).tolist()
    [0.1, 0.1, 0.1]
    """

    name = "gated"

    def __init__(
        self,
        params: SwarmParams,
        threshold: float = 0.05,
        gain: float = 0.5,
        rho: float | None = None,
        thrust: Literal["blend", "full"] = "full",
    ) -> None:
        if not threshold >= 0:
            raise ValueError(f"threshold: must be >= 0 m/s, got {threshold!r}")
        self.params = params
        self.threshold = float(threshold)
        self.cbf = CBFQP(params)
        lisic_params = params if rho is None else dataclasses.replace(params, rho=float(rho))
        self.lisic = LISIC(lisic_params, thrust=thrust)
        self.observer = DriftObserver(gain)

    def reset(self, obs: Observation) -> None:
        """Reset both layers and forget the forecast error."""
        self.cbf.reset(obs)
        self.lisic.reset(obs)
        self.observer.reset()

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The CBF-QP's output while the forecast error E_k <= ``threshold``, else LISIC's."""
        q, u_perf = check_inputs(obs, u_perf, self.params.u_max, self.name)
        if obs.forecast is None:
            raise ValueError(
                "ForecastGated: the observation carries no forecast field (it measures the "
                "forecast's error): pass forecast=FIELD to simulate()"
            )
        self.observer.observe(obs.t, q, checked_forecast(self.name, obs, obs.t, q))
        error = forecast_error(self.observer.bias)
        from_lisic = self.lisic(obs, u_perf)  # every step: its edges follow the fleet
        if error <= self.threshold:
            layer, out = "cbf", self.cbf(obs, u_perf)
        else:
            layer, out = "lisic", from_lisic
        self.observer.applied(out.u)
        return FilterOutput(
            u=out.u,
            weight=out.weight,
            status=out.status,
            info=GatedInfo(layer=layer, forecast_error=error, inner=out.info),
        )
