"""A synthetic Gulf of Mexico that goes through the same code path as HYCOM and Copernicus files.

:class:`SyntheticGulf` is a deterministic world of surface currents over the GOMu0.04 extent
(lon -98 to -76.4, lat 18.09 to 31.97), built from one stream function so that it is
divergence-free on the sphere (u = -psi_y, v = psi_x, see
:mod:`~safeswarm.ocean.synthetic._streams`):

    psi = P + T (psi_LC + psi_eddies + psi_inertial + psi_waves - P),

- psi_LC = psi0 E[S(smax(d_path, d_tongue, {d_ring}))]: the Loop Current, a jet of core
  speed psi0 / (2 W) along a fixed path from the Yucatan Channel through the Florida Straits
  into the Florida Current (d_path its signed distance), joined by the tongue that extends
  north-west over months and sheds rings every 2-18 months (capsules with signed distances
  d_tongue, d_ring; S a tanh step, smax a smooth maximum, rings present with probability
  their amplitude, see :func:`kernels.loop_current`);
- psi_eddies: Gaussian cyclones riding the tongue's front and background eddies of both
  signs drifting west;
- psi_inertial: patches of current rotating clockwise at the inertial frequency after wind
  events (anticlockwise in their outer rings, as a divergence-free field must);
- psi_waves: plane waves of 15-100 km wavelength, the strain felt across a fleet;
- T = h(d / D) the coastal taper of the distance d to land (:mod:`land`) and P the plateau of
  the nearest coast (0 left of the jet, psi0 right of it), so that speeds fall to zero at the
  coast (:mod:`coast`).

The features and their random schedule are in :mod:`features`, their state in time
(truth, or a forecast's perturbed view) in :mod:`state`.

:meth:`SyntheticGulf.hindcast` samples the truth hourly on the GOMu0.04 grid in the HYCOM
layout; :meth:`SyntheticGulf.forecast` samples a forecast hourly on the 1/12 degree grid in the
Copernicus layout. :func:`to_hycom_netcdf` and :func:`to_copernicus_netcdf` write them with the
products' encodings, for ``open_hycom`` / ``open_copernicus``. The world's constants are the
dataclass fields and are copied into every Dataset's attrs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import overload

import numpy as np
import xarray as xr
from scipy.interpolate import CubicSpline

from safeswarm.ocean.land import land_mask, signed_distance
from safeswarm.ocean.synthetic._cache import AxisKey, issue_draws, product_land, static_fields
from safeswarm.ocean.synthetic._paths import path_distance
from safeswarm.ocean.synthetic._streams import (
    LAT_REF,
    R,
    Streams,
    fourier_modes,
    gaussian_eddies,
    inertial_events,
    loop_current,
)
from safeswarm.ocean.synthetic.coast import CoastFields, blend_with_coast
from safeswarm.ocean.synthetic.features import (
    EddyParams,
    ForecastErrorParams,
    Forecasting,
    InertialParams,
    LoopCurrentParams,
    SmallScaleParams,
)
from safeswarm.ocean.synthetic.products import (
    COPERNICUS_GRID,
    GOM_EXTENT,
    HYCOM_GRID,
    MAX_LEAD,
    as_time,
    check_bounds,
    check_issue_time,
    copernicus_dataset,
    forecast_times,
    grid_axis,
    hindcast_times,
    hycom_dataset,
    to_copernicus_netcdf,
    to_hycom_netcdf,
)
from safeswarm.ocean.synthetic.state import FeatureSchedule

__all__ = ["GOM_EXTENT", "SyntheticGulf", "to_copernicus_netcdf", "to_hycom_netcdf"]

DEFAULT_LEAD = np.timedelta64(7, "D")
_POINTS_PER_CHUNK = 2_000_000  # grid nodes x times evaluated at once
_CHUNK_SPAN = 10 * 86_400.0  # [s]; features are selected per chunk of at most 10 days


def _chunks(seconds: np.ndarray, size: int):
    """Slices of at most ``size`` increasing times spanning at most ``_CHUNK_SPAN``."""
    start = 0
    for i in range(1, seconds.size + 1):
        if i == seconds.size or i - start >= size or seconds[i] - seconds[start] > _CHUNK_SPAN:
            yield slice(start, i)
            start = i


def _flat_attrs(prefix: str, params) -> dict:
    """A dataclass's fields as netCDF attributes ``prefix_name`` (tuples become arrays)."""
    out = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        out[f"{prefix}_{f.name}"] = np.asarray(value, float) if isinstance(value, tuple) else value
    return out


@dataclass(frozen=True)
class SyntheticGulf:
    """Deterministic synthetic surface currents of the Gulf of Mexico.

    Parameters
    ----------
    seed
        Non-negative integer; the whole world (truth and every forecast) follows from it.
    loop, eddies, small_scale, inertial
        Constants of the Loop Current and its rings, the background eddies, the 15-100 km
        waves and the near-inertial oscillations.
    errors
        Constants of the forecast error model.
    coast_taper
        Distance D [m] over which the stream function rises from the coast's plateau.
    epoch_start, epoch_end
        ISO dates between which the world is defined (t = 0 at ``epoch_start``).

    Notes
    -----
    The first use builds the world's coastal raster (:func:`safeswarm.ocean.land.land_mask`,
    cached on disk and memory-mapped by later processes, see
    :func:`safeswarm.ocean.land.cached_raster`); land queries check GSHHG's coarse bitmap
    first and build its polygons only for points the bitmap marks as land.
    """

    seed: int = 0
    loop: LoopCurrentParams = field(default_factory=LoopCurrentParams)
    eddies: EddyParams = field(default_factory=EddyParams)
    small_scale: SmallScaleParams = field(default_factory=SmallScaleParams)
    inertial: InertialParams = field(default_factory=InertialParams)
    errors: ForecastErrorParams = field(default_factory=ForecastErrorParams)
    coast_taper: float = 35_000.0
    epoch_start: str = "2000-01-01"
    epoch_end: str = "2040-01-01"

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ValueError(f"seed: must be a non-negative integer, got {self.seed!r}")
        if self.seed < 0:
            raise ValueError(f"seed: must be a non-negative integer, got {self.seed!r}")
        if not as_time(self.epoch_start, "epoch_start") < as_time(self.epoch_end, "epoch_end"):
            raise ValueError("epoch_start must come before epoch_end")
        if not self.coast_taper > 0.0:
            raise ValueError(f"coast_taper: must be positive, got {self.coast_taper!r}")

    # -- construction of the world (cached per instance) ----------------------------------
    @property
    def _epoch(self) -> tuple[np.datetime64, np.datetime64]:
        return as_time(self.epoch_start, "epoch_start"), as_time(self.epoch_end, "epoch_end")

    @cached_property
    def _path(self) -> tuple[np.ndarray, np.ndarray]:
        """The jet path, a cubic spline through the control points sampled every 10 km."""
        scale = R * np.cos(np.deg2rad(LAT_REF))
        x = scale * np.deg2rad(np.asarray(self.loop.path_lon))
        y = R * np.deg2rad(np.asarray(self.loop.path_lat))
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        fine = np.linspace(0.0, s[-1], int(s[-1] / 10_000.0) + 1)
        return (
            np.rad2deg(CubicSpline(s, x)(fine) / scale),
            np.rad2deg(CubicSpline(s, y)(fine) / R),
        )

    def _path_distance(self, lon: np.ndarray, lat: np.ndarray) -> Streams:
        return path_distance(lon, lat, *self._path)

    @cached_property
    def _coast(self) -> CoastFields:
        """Coastal taper and plateau from a land raster on the GOMu0.04 grid padded by 1 deg."""
        lon = grid_axis(*HYCOM_GRID[::2], GOM_EXTENT[0] - 1, GOM_EXTENT[1] + 1, (-180, 180))
        lat = grid_axis(*HYCOM_GRID[1:], GOM_EXTENT[2] - 1, GOM_EXTENT[3] + 1, (-90, 90))
        land = land_mask(lon, lat)
        right = land & (self._path_distance(lon, lat).psi > 0.0)
        distance = signed_distance(lon, lat, land)
        return CoastFields(lon, lat, distance, right, self.coast_taper, self.loop.psi0)

    @cached_property
    def _schedule(self) -> FeatureSchedule:
        start, end = self._epoch
        constants = (self.loop, self.eddies, self.small_scale, self.inertial)
        t_end = float((end - start) / np.timedelta64(1, "s"))
        return FeatureSchedule.draw(
            self.seed, t_end, constants, self._coast, self._path, self.coast_taper, GOM_EXTENT
        )

    @overload
    def _seconds(self, times: np.datetime64) -> np.floating: ...
    @overload
    def _seconds(self, times: np.ndarray) -> np.ndarray: ...
    def _seconds(self, times: np.ndarray | np.datetime64) -> np.ndarray | np.floating:
        """Seconds since the epoch's start of ``times`` (datetime64, one or an array)."""
        return (times - self._epoch[0]) / np.timedelta64(1, "s")

    def _check_times(self, t0: np.datetime64, t1: np.datetime64, what: str) -> None:
        start, end = self._epoch
        if t0 < start or t1 > end:
            raise ValueError(
                f"{what}: [{t0}, {t1}] lies outside the world's epoch [{start}, {end}]"
            )

    # -- evaluation -----------------------------------------------------------------------
    def _evaluate(self, times, lon, lat, fc: Forecasting | None, land=None):
        """(psi, u, v) of shape (nt, ny, nx), NaN on land, for increasing times.

        Times are taken in chunks that bound the memory and span at most 10 days, so that
        only the features alive in a chunk are evaluated. ``land`` is the nodes' land mask
        (default: :func:`~safeswarm.ocean.land.land_mask` of the axes).
        """
        seconds = self._seconds(times)
        land = land_mask(lon, lat) if land is None else land
        path, taper, plateau = static_fields(self, AxisKey(lon), AxisKey(lat))
        box = (lon[0], lon[-1], lat[0], lat[-1])
        out = np.empty((3, seconds.size, lat.size, lon.size))
        for chunk in _chunks(seconds, max(1, _POINTS_PER_CHUNK // (lon.size * lat.size))):
            t = seconds[chunk]
            s = self._schedule.state(t, box, fc)
            w = self.loop
            open_sea = loop_current(lon, lat, path, s.capsules, w.width, w.psi0)
            open_sea.accumulate(gaussian_eddies(lon, lat, *s.eddies))
            open_sea.accumulate(
                inertial_events(lon, lat, s.patches, s.inertial_sin, s.inertial_cos)
            )
            open_sea.accumulate(fourier_modes(lon, lat, s.kx, s.ky, s.coef))
            total = blend_with_coast(open_sea, taper, plateau)
            out[:, chunk] = total.psi, -total.psi_y, total.psi_x
        out[:, :, land] = np.nan
        return out[0], out[1], out[2]

    def _forecasting(self, issue: np.datetime64) -> Forecasting:
        s = self._schedule
        sizes = {
            "eddies": s.eddy["sigma"].size,
            "rings": s.cycles["t_shed"].size,
            "frontal": s.frontal["sigma"].size,
            "modes": s.modes["kx"].size,
            "events": s.events["amp"].size,
        }
        day = int((issue - self._epoch[0]) // np.timedelta64(1, "D"))
        draws = issue_draws(self.seed, day, tuple(sizes.items()))
        return Forecasting(float(self._seconds(issue)), draws, self.errors)

    def surface_current(self, times, lon, lat, *, issue_time=None) -> xr.Dataset:
        """The world on any lon/lat grid, in the canonical layout of ``open_hycom``.

        Parameters
        ----------
        times
            Strictly increasing times (datetime64 or ISO strings, UTC) inside the epoch.
        lon, lat
            Strictly increasing grid axes [deg] inside the GOMu0.04 extent.
        issue_time
            None for the truth; a forecast issue time (12:00 UTC) for that forecast's view,
            then ``times`` must lie within 10 days after it.

        Returns
        -------
        xarray.Dataset
            ``water_u``, ``water_v`` [m/s] and ``psi`` [m^2/s] on (time, lat, lon), NaN on land.
        """
        times = np.atleast_1d(np.asarray([as_time(t, "times") for t in np.ravel(times)]))
        if np.any(np.diff(times) <= np.timedelta64(0, "s")):
            raise ValueError("times: must be strictly increasing")
        lon, lat = np.asarray(lon, float), np.asarray(lat, float)
        e = GOM_EXTENT
        for name, axis, (lo, hi) in (("lon", lon, e[:2]), ("lat", lat, e[2:])):
            if axis.ndim != 1 or axis.size < 1 or np.any(np.diff(axis) <= 0):
                raise ValueError(f"{name}: need a strictly increasing 1-D axis")
            if axis[0] < lo - 1e-9 or axis[-1] > hi + 1e-9:
                raise ValueError(f"{name}: must lie in the GOMu0.04 extent [{lo}, {hi}]")
        self._check_times(times.min(), times.max(), "times")
        fc = None
        if issue_time is not None:
            issue = check_issue_time(issue_time)
            if times.min() < issue or times.max() > issue + MAX_LEAD:
                raise ValueError(f"times: a forecast covers [{issue}, {issue + MAX_LEAD}]")
            fc = self._forecasting(issue)
        psi, u, v = self._evaluate(times, lon, lat, fc)
        dims = ("time", "lat", "lon")
        return xr.Dataset(
            {
                "water_u": (dims, u, {"units": "m s-1"}),
                "water_v": (dims, v, {"units": "m s-1"}),
                "psi": (dims, psi, {"units": "m2 s-1", "long_name": "stream function"}),
            },
            coords={"time": times.astype("datetime64[ns]"), "lat": lat, "lon": lon},
            attrs=self.attrs(),
        )

    # -- products -------------------------------------------------------------------------
    def hindcast(self, bounds, start, end) -> xr.Dataset:
        """The truth, hourly on the GOMu0.04 grid, in the HYCOM layout.

        Parameters
        ----------
        bounds
            (lon_min, lon_max, lat_min, lat_max) [deg] inside the GOMu0.04 extent; the grid is
            the smallest box of GOMu0.04 nodes (lon -98 + k/25, lat 18.09 + k/25) covering it.
        start, end
            UTC times (datetime64 or ISO strings); the hourly steps covering [start, end].

        Returns
        -------
        xarray.Dataset
            ``water_u``, ``water_v`` [m/s] on (time, depth, lat, lon), one depth 0 m, NaN on
            land; write it with :func:`to_hycom_netcdf`.
        """
        times, lon, lat, u, v = self._hindcast_values(bounds, start, end)
        return hycom_dataset(times, lon, lat, u, v, {**self.attrs(), "product": "hindcast"})

    def _hindcast_values(self, bounds, start, end) -> tuple[np.ndarray, ...]:
        """(times, lon, lat, u, v) of :meth:`hindcast` (u, v float64 (time, lat, lon))."""
        lon0, lon1, lat0, lat1 = check_bounds(bounds)
        times = hindcast_times(start, end)
        self._check_times(times[0], times[-1], "hindcast")
        lon = grid_axis(HYCOM_GRID[0], HYCOM_GRID[2], lon0, lon1, GOM_EXTENT[:2])
        lat = grid_axis(HYCOM_GRID[1], HYCOM_GRID[2], lat0, lat1, GOM_EXTENT[2:])
        land = product_land(HYCOM_GRID, lon, lat)
        _, u, v = self._evaluate(times, lon, lat, None, land)
        return times, lon, lat, u, v

    def forecast(self, issue_time, bounds, lead: np.timedelta64 = DEFAULT_LEAD, *,
                 since: np.timedelta64 | None = None) -> xr.Dataset:  # fmt: skip
        """A forecast issued at ``issue_time``, hourly on the 1/12 degree grid, Copernicus layout.

        Parameters
        ----------
        issue_time
            Daily at 12:00 UTC (datetime64 or ISO string); anything else raises ValueError.
        bounds
            (lon_min, lon_max, lat_min, lat_max) [deg]; the covering 1/12 degree nodes
            (lon -180 + k/12, lat -80 + k/12) inside the GOMu0.04 extent.
        lead
            Forecast length in (0, 10 days] (timedelta64 or datetime.timedelta); the hourly
            steps cover [issue_time, issue_time + lead].
        since
            Leave out the steps before ``issue_time + since`` (timedelta64, default none): a
            later part of the same forecast, with the same values.

        Returns
        -------
        xarray.Dataset
            ``uo``, ``vo`` float32 [m s-1] on (time, depth, latitude, longitude), NaN on land,
            hourly from issue_time; write it with :func:`to_copernicus_netcdf`.
            Deterministic given (seed, issue_time); its error grows with lead (see
            :mod:`~safeswarm.ocean.synthetic.features`).
        """
        issue = check_issue_time(issue_time)
        times, lon, lat, u, v = self._forecast_values(issue, bounds, lead, since)
        attrs = {**self.attrs(), "product": "forecast", "issue_time": str(issue)}
        return copernicus_dataset(times, lon, lat, u, v, attrs)

    def _forecast_values(self, issue_time, bounds, lead, since) -> tuple[np.ndarray, ...]:
        """(times, lon, lat, u, v) of :meth:`forecast` (u, v float64 (time, lat, lon))."""
        issue = check_issue_time(issue_time)
        times = forecast_times(issue, lead)
        if since is not None:
            times = times[times >= issue + since]
            if times.size == 0:
                raise ValueError(f"since: {since} leaves no step of a {lead} forecast")
        self._check_times(times[0], times[-1], "forecast")
        lon0, lon1, lat0, lat1 = check_bounds(bounds)
        lon = grid_axis(COPERNICUS_GRID[0], COPERNICUS_GRID[2], lon0, lon1, GOM_EXTENT[:2])
        lat = grid_axis(COPERNICUS_GRID[1], COPERNICUS_GRID[2], lat0, lat1, GOM_EXTENT[2:])
        land = product_land(COPERNICUS_GRID, lon, lat)
        _, u, v = self._evaluate(times, lon, lat, self._forecasting(issue), land)
        return times, lon, lat, u, v

    # -- descriptions ---------------------------------------------------------------------
    def attrs(self) -> dict:
        """The world's constants as flat netCDF attributes (Parcels style)."""
        return {
            "title": "safeswarm synthetic Gulf of Mexico surface currents",
            "source": "safeswarm.ocean.SyntheticGulf",
            "seed": int(self.seed),
            "coast_taper": float(self.coast_taper),
            "epoch_start": str(self.epoch_start),
            "epoch_end": str(self.epoch_end),
            **_flat_attrs("loop", self.loop),
            **_flat_attrs("eddies", self.eddies),
            **_flat_attrs("small_scale", self.small_scale),
            **_flat_attrs("inertial", self.inertial),
            **_flat_attrs("errors", self.errors),
        }

    def shedding_times(self) -> np.ndarray:
        """Times (datetime64[s]) at which the Loop Current sheds a ring, within the epoch."""
        start, end = self._epoch
        t = start + (self._schedule.cycles["t_shed"] * 1e3).astype("timedelta64[ms]")
        return t[(t >= start) & (t <= end)].astype("datetime64[s]")

    def rings(self, time) -> xr.Dataset:
        """The rings alive at ``time``: centre (lon, lat) [deg], radius [m], amplitude, birth."""
        t = np.array([float(self._seconds(as_time(time, "time")))])
        s = self._schedule
        idx = s.rings_alive(t[0], t[0])
        lon, lat = s.ring_centres(t, idx)
        amp = s.ring_amplitude(t, idx, lon, lat)[0]
        born = self._epoch[0] + (s.cycles["t_shed"][idx] * 1e3).astype("timedelta64[ms]")
        return xr.Dataset(
            {
                "lon": ("ring", lon[0]),
                "lat": ("ring", lat[0]),
                "radius": ("ring", s.cycles["radius"][idx], {"units": "m"}),
                "amplitude": ("ring", amp),
                "shed_time": ("ring", born.astype("datetime64[ns]")),
            }
        )

    def inertial_patches(self, time) -> xr.Dataset:
        """The inertial patches active at ``time``.

        Centre (lon, lat) [deg], sigma [m], wind event, inertial period [h] and speed at the centre
        [m/s].
        """
        out = self._schedule.inertial_patches(float(self._seconds(as_time(time, "time"))))
        out["period"] = out["period"] / 3600.0
        units = {"sigma": "m", "period": "h", "speed": "m s-1"}
        return xr.Dataset(
            {name: ("patch", values, {"units": units[name]} if name in units else {})
             for name, values in out.items()}
        )  # fmt: skip

    def loop_current_north(self, times) -> np.ndarray:
        """Northernmost latitude [deg] reached by the Loop Current's tongue at ``times``."""
        times = np.asarray([as_time(t, "times") for t in np.ravel(times)])
        tongue = self._schedule.tongue(self._seconds(times))
        reach = np.maximum(tongue["length"] * np.sin(tongue["heading"]), 0.0) + tongue["radius"]
        return self.loop.anchor_lat + np.rad2deg(reach / R)
