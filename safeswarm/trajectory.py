"""The trajectory Dataset and its CF-1.8 file.

:func:`trajectory_dataset` builds the ``xarray.Dataset`` that :func:`safeswarm.sim.simulate`
returns (positions, controls, currents, filter weights and status of every vessel at every
control instant, with the parameters and the mission in its attributes);
:func:`trajectory_params` and :func:`trajectory_mission` read those attributes back.
:func:`write_trajectory` stores a trajectory as a CF-1.8 trajectory file (discrete sampling
geometry, featureType "trajectory") and :func:`read_trajectory` gives the Dataset back.
"""

from __future__ import annotations

import datetime
import enum
import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission

__all__ = [
    "FilterStatus",
    "read_trajectory",
    "trajectory_dataset",
    "trajectory_mission",
    "trajectory_params",
    "write_trajectory",
]


class FilterStatus(enum.IntEnum):
    """Per-vessel outcome of one filter call (stored as int8 in trajectories).

    Defined here, below the safety layers, so that what reads trajectories (metrics, theory,
    plots) never imports a filter; :mod:`safeswarm.filters` exports it too.
    """

    OK = 0  #: the filter solved its problem as posed
    RELAXED = 1  #: constraints were relaxed (slack active) to find a control
    FAILED = 2  #: the solver failed; the control is a documented fallback

    @classmethod
    def meanings(cls) -> str:
        """CF ``flag_meanings`` string: ``"ok relaxed failed"``."""
        return " ".join(s.name.lower() for s in cls)


#: Attributes of a trajectory's variables (in memory and in its file).
_ATTRS: dict[str, dict[str, str]] = {
    "time": {"units": "s", "long_name": "time"},
    "agent": {"long_name": "vessel index", "units": "1", "cf_role": "trajectory_id"},
    "position": {"units": "m", "long_name": "vessel position (x east, y north)"},
    "u_perf": {
        "units": "m s-1",
        "long_name": "vessel velocity through the water asked by the performance policy",
    },
    "u": {
        "units": "m s-1",
        "long_name": "vessel velocity through the water applied (after the safety filter)",
    },
    "current": {"units": "m s-1", "long_name": "sea water velocity at the vessel (truth)"},
    "weight": {"units": "1", "long_name": "weight of the safety term of the safety filter"},
    "status": {"long_name": "safety filter status"},
    "stranded": {"long_name": "vessel stranded on land"},
    "mode": {"long_name": "safety filter mode"},
    "observed_position": {
        "units": "m",
        "long_name": "vessel position seen by the controllers (with the position noise)",
    },
    "failed": {"long_name": "vessel thruster failed"},
    "dropped_links": {"units": "1", "long_name": "number of pairs within R_com dropped"},
    "u_applied": {
        "units": "m s-1",
        "long_name": "vessel velocity through the water delivered by the actuator at t",
    },
}
#: Optional variables of a trajectory with faults (:mod:`safeswarm.faults`) and their dims.
_FAULT_DIMS: dict[str, tuple[str, ...]] = {
    "observed_position": ("time", "agent", "component"),
    "failed": ("time", "agent"),
    "u_applied": ("time", "agent", "component"),
    "dropped_links": ("time",),
}


def trajectory_dataset(
    times: np.ndarray,
    position: np.ndarray,
    *,
    params: SwarmParams,
    mission: Mission,
    u_perf: np.ndarray | None = None,
    u: np.ndarray | None = None,
    current: np.ndarray | None = None,
    weight: np.ndarray | None = None,
    status: np.ndarray | None = None,
    stranded: np.ndarray | None = None,
    mode: np.ndarray | None = None,
    modes: tuple[str, ...] = (),
    settings: SimSettings | None = None,
    filter_name: str = "",
    policy_name: str = "",
    observed_position: np.ndarray | None = None,
    failed: np.ndarray | None = None,
    u_applied: np.ndarray | None = None,
    dropped_links: np.ndarray | None = None,
    faults: str | None = None,
) -> xr.Dataset:
    """Build a trajectory Dataset from arrays (the simulator's output format).

    Variables: ``position``, ``u_perf``, ``u``, ``current`` (time, agent, component) in m and
    m/s; ``weight`` (time, agent); ``status`` (time, agent) int8 with CF flag attributes
    (:class:`FilterStatus`); ``stranded`` (time, agent) bool. Coordinates: ``time`` [s],
    ``agent``, ``component`` ("x", "y"). Attributes ``params``, ``mission``, ``settings`` are
    JSON strings; ``filter`` and ``policy`` name the controllers. Missing arrays default to
    zeros (status ok, not stranded), which lets tests build trajectories by hand. A filter
    with named ``modes`` adds ``mode`` (time, agent) int8, indices into the space-separated
    names of its ``flag_meanings`` attribute. A simulation with faults adds those of
    ``observed_position``, ``failed`` (bool), ``u_applied`` and ``dropped_links`` (time,
    int64) it is given, and the
    attribute ``faults`` (JSON of :meth:`safeswarm.faults.FaultSet.to_dict`).
    """
    times = np.asarray(times, dtype=float)
    position = np.asarray(position, dtype=float)
    nt, n = position.shape[:2]
    if position.shape != (nt, n, 2) or times.shape != (nt,):
        raise ValueError(f"position: expected shape ({times.shape[0]}, N, 2), got {position.shape}")
    if nt > 1 and np.any(np.diff(times) <= 0):
        raise ValueError("times: must be strictly increasing")
    zeros3 = np.zeros((nt, n, 2))
    vec = ("time", "agent", "component")
    ds = xr.Dataset(
        {
            "position": (vec, position, _ATTRS["position"]),
            "u_perf": (vec, zeros3 if u_perf is None else u_perf, _ATTRS["u_perf"]),
            "u": (vec, zeros3 if u is None else u, _ATTRS["u"]),
            "current": (vec, zeros3 if current is None else current, _ATTRS["current"]),
            "weight": (
                ("time", "agent"),
                np.zeros((nt, n)) if weight is None else weight,
                _ATTRS["weight"],
            ),
            "status": (
                ("time", "agent"),
                np.zeros((nt, n), np.int8) if status is None else np.asarray(status, np.int8),
                {
                    **_ATTRS["status"],
                    "flag_values": np.array([s.value for s in FilterStatus], np.int8),
                    "flag_meanings": FilterStatus.meanings(),
                },
            ),
            "stranded": (
                ("time", "agent"),
                np.zeros((nt, n), bool) if stranded is None else np.asarray(stranded, bool),
                _ATTRS["stranded"],
            ),
        },
        coords={
            "time": ("time", times, _ATTRS["time"]),
            "agent": ("agent", np.arange(n), _ATTRS["agent"]),
            "component": ["x", "y"],
        },
        attrs={
            "params": params.to_json(),
            "mission": mission.to_json(),
            "settings": json.dumps((settings or SimSettings()).to_dict()),
            "filter": filter_name,
            "policy": policy_name,
        },
    )
    if mode is not None:
        if not modes:
            raise ValueError("mode: given without the names of the modes")
        ds["mode"] = (
            ("time", "agent"),
            np.asarray(mode, np.int8),
            {
                **_ATTRS["mode"],
                "flag_values": np.arange(len(modes), dtype=np.int8),
                "flag_meanings": " ".join(modes),
            },
        )
    given = {"observed_position": observed_position, "failed": failed, "u_applied": u_applied,
             "dropped_links": dropped_links}  # fmt: skip
    dtypes = {"failed": bool, "dropped_links": np.int64}
    for name, values in given.items():
        if values is not None:
            values = np.asarray(values, dtypes.get(name, float))
            ds[name] = (_FAULT_DIMS[name], values, _ATTRS[name])
    if faults is not None:
        ds.attrs["faults"] = faults
    return ds


def trajectory_params(traj: xr.Dataset) -> SwarmParams:
    """The :class:`SwarmParams` stored in a trajectory's attributes."""
    return SwarmParams.from_json(traj.attrs["params"])


def trajectory_mission(traj: xr.Dataset) -> Mission:
    """The :class:`Mission` stored in a trajectory's attributes."""
    return Mission.from_json(traj.attrs["mission"])


#: Variables of a trajectory file that :func:`read_trajectory` does not return (derived or
#: descriptive: the frame's coordinates, the vector components' names, the grid mapping).
_FILE_ONLY = ("x", "y", "lon", "lat", "component_name", "local_frame")
#: Global attributes that :func:`write_trajectory` adds (and :func:`read_trajectory` drops).
_FILE_GLOBALS = ("Conventions", "featureType", "title", "history")
_TIME_CF = {
    "units": "seconds since 1970-01-01 00:00:00",
    "calendar": "standard",
    "standard_name": "time",
    "long_name": "time",
    "axis": "T",
}
_STRANDED_FLAGS = {"flag_values": np.array([0, 1], np.int8), "flag_meanings": "afloat stranded"}
_FAILED_FLAGS = {"flag_values": np.array([0, 1], np.int8), "flag_meanings": "working failed"}


def _frame_coordinates(traj: xr.Dataset, frame: LocalFrame | None) -> dict[str, tuple]:
    """The file's coordinates of the vessels: x, y [m] and, for a geographic frame, lon, lat [deg].

    x, y of the mission frame (CF projection coordinates); lon, lat = ``frame.to_lonlat(x, y)``.
    """
    dims = ("time", "agent")
    x = traj["position"].sel(component="x").transpose(*dims).values
    y = traj["position"].sel(component="y").transpose(*dims).values
    plane = "mission frame" if frame is not None else "plane of the analytic field"
    coords = {
        "x": (dims, x, {"standard_name": "projection_x_coordinate", "units": "m",
                        "long_name": f"vessel x (east) in the {plane}"}),
        "y": (dims, y, {"standard_name": "projection_y_coordinate", "units": "m",
                        "long_name": f"vessel y (north) in the {plane}"}),
    }  # fmt: skip
    if frame is not None:
        lon, lat = frame.to_lonlat(x, y)
        coords["lon"] = (dims, lon, {"standard_name": "longitude", "units": "degrees_east",
                                     "long_name": "vessel longitude"})  # fmt: skip
        coords["lat"] = (dims, lat, {"standard_name": "latitude", "units": "degrees_north",
                                     "long_name": "vessel latitude"})  # fmt: skip
    return coords


def _grid_mapping(frame: LocalFrame) -> dict:
    """CF grid-mapping attributes of ``frame``: its projection :attr:`LocalFrame.crs`, with its WKT.

    The azimuthal-equidistant projection on the WGS84 ellipsoid centred on (lon0, lat0).
    """
    return {"long_name": "local frame of the mission", **frame.crs.to_cf()}


def write_trajectory(traj: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write a trajectory Dataset (:func:`trajectory_dataset`) as a CF-1.8 trajectory file.

    The file is a discrete sampling geometry (featureType "trajectory", orthogonal layout: one
    time axis shared by the vessels) on dims (agent, time), vectors on (component, agent,
    time): ``time`` in "seconds since 1970-01-01 00:00:00" (the POSIX seconds of a geographic
    mission; an analytic mission's clock read on that axis), ``agent`` int32 with
    ``cf_role = "trajectory_id"``, ``position`` stored as the projection coordinates ``x``,
    ``y`` [m] of the mission frame, the vector components named by the char variable
    ``component_name``, ``stranded`` as int8 flags. A geographic mission adds the vessels'
    ``lon``, ``lat`` [deg] and its frame as the grid-mapping variable ``local_frame``. No
    coordinate carries a ``_FillValue``. :func:`read_trajectory` gives ``traj`` back.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    frame = trajectory_mission(traj).frame
    names = [str(c) for c in traj["component"].values]
    if names != ["x", "y"]:
        raise ValueError(f"traj: components must be ('x', 'y'), got {names}")
    coords = _frame_coordinates(traj, frame)
    coords["component_name"] = ("component", np.array(names), {"long_name": "vector component"})
    ds = traj.drop_vars(["position", "component"]).assign_coords(coords)
    ds["time"].attrs = dict(_TIME_CF)
    ds["agent"] = ds["agent"].astype(np.int32)
    ds["stranded"] = ds["stranded"].astype(np.int8).assign_attrs(_STRANDED_FLAGS)
    if "failed" in ds:
        ds["failed"] = ds["failed"].astype(np.int8).assign_attrs(_FAILED_FLAGS)
    if frame is not None:
        ds["local_frame"] = ((), np.int32(0), _grid_mapping(frame))
        for name in ds.data_vars:
            if name != "local_frame":
                ds[name].attrs["grid_mapping"] = "local_frame"
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    ds.attrs = {
        "Conventions": "CF-1.8",
        "featureType": "trajectory",
        "title": f"safeswarm trajectory: safety filter {traj.attrs['filter']!r}, performance "
        f"policy {traj.attrs['policy']!r}",
        "history": f"{now} written by safeswarm.trajectory.write_trajectory",
        **traj.attrs,
    }
    ds = ds.transpose("component", "agent", "time")
    encoding: dict[str, dict] = {str(name): {"_FillValue": None} for name in ds.coords}
    encoding["component_name"]["dtype"] = "S1"  # a char array: CF has no vlen strings
    ds.to_netcdf(path, engine="netcdf4", encoding=encoding)
    return path


def read_trajectory(path: str | os.PathLike[str]) -> xr.Dataset:
    """The trajectory Dataset stored by :func:`write_trajectory` in ``path``.

    Time stays float seconds (the file is read with ``decode_times=False``); the result is
    the Dataset that was written (``xarray.testing.assert_identical`` holds).

    Raises
    ------
    ValueError
        ``path`` is not a trajectory file of :func:`write_trajectory`.
    """
    ds = xr.load_dataset(path, engine="netcdf4", decode_times=False).drop_encoding()
    if ds.attrs.get("featureType") != "trajectory" or "mission" not in ds.attrs:
        raise ValueError(
            f"{path}: not a safeswarm trajectory file (CF featureType 'trajectory' with a "
            "'mission' attribute, as write_trajectory writes)"
        )
    ds = ds.transpose("time", "agent", "component")
    names = [str(c) for c in ds["component_name"].values]
    position = np.stack([ds["x"].values, ds["y"].values], axis=-1)
    out = ds.drop_vars([v for v in _FILE_ONLY if v in ds.variables])
    out = out.assign(position=(("time", "agent", "component"), position, _ATTRS["position"]))
    out = out.assign_coords(component=names)
    out["time"].attrs = dict(_ATTRS["time"])
    out["agent"] = out["agent"].astype(np.int64)
    out["stranded"] = out["stranded"].astype(bool)
    for name in out.data_vars:
        out[name].attrs.pop("grid_mapping", None)
    out["stranded"].attrs = dict(_ATTRS["stranded"])
    if "failed" in out:
        out["failed"] = out["failed"].astype(bool)
        out["failed"].attrs = dict(_ATTRS["failed"])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in _FILE_GLOBALS}
    return out[["position", *(v for v in out.data_vars if v != "position")]]
