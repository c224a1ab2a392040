"""An online estimate of the forecast's error from the fleet's own motion (beyond the paper).

The optimising filters predict each vessel's next position with the forecast current v^.
In FC-HC the forecast is wrong by about twice the thrust along the vessels
(``paper/diagnosis/``), so their barrier rows are written for drifts that do not happen.
Yet every step the filter sees where its vessels went under the control it gave them: over
the control period the vessel moved by

    q_k - q_{k-1} = int (v(t, q(t)) + u_{k-1}) dt,

so the drift the ocean gave, averaged over the step, is (q_k - q_{k-1}) / dt_k - u_{k-1}
(dt_k = t_k - t_{k-1}; the control is held over the step). Its difference from the drift the
forecast predicted at the step's start is the innovation

    e_k,i = (q_k,i - q_{k-1},i) / dt_k - u_{k-1},i - v^(t_{k-1}, q_{k-1},i),

and the observer keeps an exponential average of it per vessel,

    b_k = (1 - beta) b_{k-1} + beta e_k,   b_0 = 0,   0 < beta <= 1,

a disturbance observer under the model "the forecast's error at a vessel changes slowly
over a control period". The filters then predict with v^ + b_k: forecast errors of ocean
models are correlated over hours and tens of kilometres, so the error of the last step is a
good guess of the next one's. With beta = 1 the estimate is the last innovation; a smaller
beta averages out position noise (GNSS noise of sigma m adds sqrt(2) sigma / dt_k to each
innovation) at the cost of following the error more slowly. The innovation also takes up
whatever makes the applied control differ from the commanded one (actuator lags, a failed
thruster), which is the drift the filter should expect as well.
"""

from __future__ import annotations

import numpy as np

from safeswarm._arrays import read_only_view

__all__ = ["DriftObserver"]


class DriftObserver:
    """The per-vessel forecast-error estimate b_k (module docstring).

    Parameters
    ----------
    gain : float
        beta in (0, 1], the weight of the newest innovation.

    Notes
    -----
    Use: :meth:`reset` at a mission's start; every control step :meth:`observe` with the
    time, the positions and the forecast there (before the step's control is chosen), then
    :meth:`applied` with the control given. :attr:`bias` is b_k (N, 2) [m/s], zero until two
    observations with a control between them have been seen.
    """

    def __init__(self, gain: float) -> None:
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"drift gain: must be in (0, 1], got {gain!r}")
        self.gain = float(gain)
        self.reset()

    def reset(self) -> None:
        """Forget every observation: b = 0."""
        self._bias: np.ndarray | None = None
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._control: np.ndarray | None = None

    @property
    def bias(self) -> np.ndarray | None:
        """b_k (N, 2) [m/s], or None before the first innovation (read-only)."""
        return read_only_view(self._bias)

    def observe(self, t: float, q: np.ndarray, v_forecast: np.ndarray) -> None:
        """Take in the positions ``q`` (N, 2) [m] at ``t`` [s] and the forecast there.

        ``v_forecast`` (N, 2) [m/s] is the forecast current at ``q``; b is updated with the
        innovation of the step since the last observation, if a control was given in between
        and time moved on.

        A change of fleet size starts the estimate afresh (b = 0).
        """
        q = np.array(q, dtype=float)
        v_forecast = np.array(v_forecast, dtype=float)
        last, control = self._last, self._control
        if last is not None and last[1].shape != q.shape:
            self.reset()
            last, control = None, None
        if last is not None and control is not None and t > last[0]:
            t0, q0, v0 = last
            innovation = (q - q0) / (t - t0) - control - v0
            if self._bias is None:
                self._bias = np.zeros_like(q)
            self._bias = (1.0 - self.gain) * self._bias + self.gain * innovation
        self._last = (float(t), q, v_forecast)
        self._control = None

    def applied(self, u: np.ndarray) -> None:
        """Record the control (N, 2) [m/s] given after the last observation."""
        self._control = np.array(u, dtype=float)

    def corrected(self, v_forecast: np.ndarray) -> np.ndarray:
        """v^ + b (N, 2): the forecast corrected by the estimate (v^ itself before it)."""
        return v_forecast if self._bias is None else v_forecast + self._bias
