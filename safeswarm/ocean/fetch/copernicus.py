"""Copernicus Marine currents through the official toolbox into Copernicus-layout files.

:func:`fetch_copernicus` asks the ``copernicusmarine`` toolbox (the optional extra
``fetch``: ``pip install "safeswarm[fetch]"``, version 2.0 or newer) for a lazy subset,
``copernicusmarine.open_dataset(dataset_id=..., variables=[u, v], minimum_longitude=...,
maximum_longitude=..., minimum_latitude=..., maximum_latitude=..., start_datetime=...,
end_datetime=..., minimum_depth=d, maximum_depth=d, coordinates_selection_method=
"outside")``: "outside" returns the nodes that contain the box and the window, and equal
depth bounds the level nearest d (d = 0 for the surface; a dataset without a depth axis,
such as the sea-level L4 products, ignores them). The selection of
:mod:`safeswarm.ocean.fetch.request` is then applied to what came back, each span is
downloaded and written as ``<dataset id>[_R<issue>]_<span start>.nc`` in the Copernicus
layout: the product's variables as float32 with NaN on land, on (time, [depth,] latitude,
longitude), time in hours since 1950-01-01, CF-1.8 attributes with ``axis`` on every
coordinate. With an issue time, a scalar coordinate ``forecast_reference_time`` (CF
standard_name forecast_reference_time, seconds since 1970-01-01) records it.

Credentials are the toolbox's business: it reads them from the environment variables
COPERNICUSMARINE_SERVICE_USERNAME and COPERNICUSMARINE_SERVICE_PASSWORD or from the file
that ``copernicusmarine login`` writes (``~/.copernicusmarine/``), and asks for them at a
terminal; nothing here reads, stores or prints them.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType

import numpy as np
import xarray as xr

from safeswarm.ocean.cf_currents import open_currents
from safeswarm.ocean.fetch.request import (
    FetchError,
    FetchRequest,
    Progress,
    cf_coordinate_attrs,
    check_velocity,
    every,
    file_stamp,
    now_utc,
    select_covering,
    write_spans,
)
from safeswarm.ocean.readers import open_copernicus

__all__ = ["COPERNICUS_VARIABLES", "DEFAULT_DATASET_ID", "fetch_copernicus"]

#: GLOBAL_ANALYSISFORECAST_PHY_001_024, hourly mean surface currents uo/vo at 1/12 degree
#: (the study's forecast product; dataset ids as the Copernicus Marine catalogue lists them).
DEFAULT_DATASET_ID = "cmems_mod_glo_phy_anfc_0.083deg_PT1H-m"
#: The (eastward, northward) variables of the datasets known here: the default; the same
#: product's hourly merged currents (utotal = uo + tides + Stokes drift); the sea-level L4
#: products' daily surface geostrophic currents (SEALEVEL_GLO_PHY_L4_NRT_008_046 and the
#: multi-year SEALEVEL_GLO_PHY_L4_MY_008_047). Other datasets need ``variables``.
COPERNICUS_VARIABLES: dict[str, tuple[str, str]] = {
    DEFAULT_DATASET_ID: ("uo", "vo"),
    "cmems_mod_glo_phy_anfc_merged-uv_PT1H-i": ("utotal", "vtotal"),
    "cmems_obs-sl_glo_phy-ssh_nrt_allsat-l4-duacs-0.125deg_P1D": ("ugos", "vgos"),
    "cmems_obs-sl_glo_phy-ssh_my_allsat-l4-duacs-0.125deg_P1D": ("ugos", "vgos"),
}
#: The pairs ``open_copernicus`` reads by name; files of other pairs are checked with
#: ``open_currents``, which reads them by standard_name.
_NAMED_PAIRS = (("uo", "vo"), ("utotal", "vtotal"))
_LOGIN_HINT = (
    "log in once with `copernicusmarine login` (it stores them in ~/.copernicusmarine/) or "
    "set COPERNICUSMARINE_SERVICE_USERNAME and COPERNICUSMARINE_SERVICE_PASSWORD; an "
    "account is free at https://data.marine.copernicus.eu/register"
)


def fetch_copernicus(
    request: FetchRequest,
    out: str | os.PathLike[str],
    dataset_id: str = DEFAULT_DATASET_ID,
    variables: tuple[str, str] | None = None,
    issued: np.datetime64 | None = None,
    progress: Progress = every,
) -> list[Path]:
    """Fetch Copernicus Marine currents into Copernicus-layout files, one per span.

    Parameters
    ----------
    request, out, progress
        As in :func:`~safeswarm.ocean.fetch.hycom.fetch_hycom`.
    dataset_id
        The Copernicus Marine dataset.
    variables
        Its (eastward, northward) current variables; default: those of
        :data:`COPERNICUS_VARIABLES`.
    issued
        The forecast's issue time (UTC), written as ``forecast_reference_time``.

    Returns
    -------
    list of pathlib.Path
        As in :func:`~safeswarm.ocean.fetch.hycom.fetch_hycom`.

    Raises
    ------
    FetchError
        If the toolbox is not installed, finds no valid credentials, cannot reach the
        service (with the hint that fetching needs network access) or refuses the request,
        or the dataset does not cover the request, or a file does not read back.
    """
    if variables is None:
        if dataset_id not in COPERNICUS_VARIABLES:
            raise FetchError(
                f"dataset {dataset_id}: its current variables are not known here; give them "
                f"(--variables U,V); known datasets: {', '.join(COPERNICUS_VARIABLES)}"
            )
        variables = COPERNICUS_VARIABLES[dataset_id]
    toolbox = _toolbox()
    lon0, lon1, lat0, lat1 = request.box
    depth = 0.0 if request.depth is None else request.depth
    ds = _open(
        toolbox,
        dataset_id=dataset_id,
        variables=list(variables),
        minimum_longitude=lon0,
        maximum_longitude=lon1,
        minimum_latitude=lat0,
        maximum_latitude=lat1,
        start_datetime=np.datetime_as_string(request.start, unit="s"),
        end_datetime=np.datetime_as_string(request.end, unit="s"),
        minimum_depth=depth,
        maximum_depth=depth,
        coordinates_selection_method="outside",
    )
    where = f"Copernicus Marine dataset {dataset_id}"
    window, lon_runs, lon = _select(ds, variables, request, where)
    stamp = "" if issued is None else f"_R{file_stamp(issued)}"
    history = f"{now_utc()} safeswarm fetch copernicus: {request.describe()} from {where}"
    read = open_copernicus if tuple(variables) in _NAMED_PAIRS else open_currents
    return write_spans(
        window,
        lon_runs,
        out,
        span=request.span,
        prefix=f"{dataset_id}{stamp}",
        load=lambda part: _load(part, toolbox),
        build=lambda piece: _copernicus_file(
            piece.assign_coords(longitude=lon), dataset_id, issued, history
        ),
        write=_write,
        read=read,
        progress=progress,
        lon="longitude",
    )


def _toolbox() -> ModuleType:
    try:
        import copernicusmarine
    except ImportError as err:
        raise FetchError(
            'the Copernicus Marine toolbox is not installed: pip install "safeswarm[fetch]"'
        ) from err
    return copernicusmarine


def _errors(toolbox: ModuleType) -> tuple[tuple[type[Exception], ...], ...]:
    """The toolbox's exceptions by meaning: credentials, network, refused requests."""
    import botocore.exceptions

    credentials = (toolbox.CredentialsCannotBeNone, toolbox.InvalidUsernameOrPassword)
    network = (
        toolbox.CouldNotConnectToAuthenticationSystem,
        OSError,  # requests' errors are OSErrors
        botocore.exceptions.BotoCoreError,
        botocore.exceptions.ClientError,
    )
    refused = (
        toolbox.DatasetNotFound,
        toolbox.DatasetVersionNotFound,
        toolbox.DatasetVersionPartNotFound,
        toolbox.VariableDoesNotExistInTheDataset,
        toolbox.CoordinatesOutOfDatasetBounds,
        toolbox.WrongDatetimeFormat,
        toolbox.ServiceNotSupported,
        toolbox.NoServiceAvailable,
        toolbox.ServiceNotAvailable,
        toolbox.ServiceDoesNotExistForCommand,
    )
    return credentials, network, refused


def _network_hint(err: Exception) -> FetchError:
    return FetchError(
        f"cannot reach the Copernicus Marine service: {type(err).__name__}: {err}; fetching "
        f"needs network access (to auth.marine.copernicus.eu and the data stores)"
    )


def _open(toolbox: ModuleType, **kwargs: object) -> xr.Dataset:
    """``toolbox.open_dataset(**kwargs)``, its failures as one-line :class:`FetchError`."""
    credentials, network, refused = _errors(toolbox)
    try:
        ds = toolbox.open_dataset(**kwargs)
    except credentials as err:
        raise FetchError(f"Copernicus Marine credentials missing or invalid ({err}): "
                         f"{_LOGIN_HINT}") from err  # fmt: skip
    except refused as err:
        raise FetchError(f"Copernicus Marine refused the request: {err}") from err
    except network as err:
        raise _network_hint(err) from err
    if ds is None:  # the toolbox returns None when it had to ask for credentials and could not
        raise FetchError(f"the Copernicus Marine toolbox found no credentials: {_LOGIN_HINT}")
    return ds


def _load(part: xr.Dataset, toolbox: ModuleType) -> xr.Dataset:
    _, network, _ = _errors(toolbox)
    try:
        return part.load()
    except network as err:
        raise _network_hint(err) from err


def _select(
    ds: xr.Dataset, variables: tuple[str, str], request: FetchRequest, where: str
) -> tuple[xr.Dataset, list[slice], np.ndarray]:
    """The covering nodes and the one depth level of what the toolbox returned (lazy)."""
    missing = [name for name in variables if name not in ds.data_vars]
    if missing:
        raise FetchError(f"{where}: returned no {', '.join(missing)} (has {list(ds.data_vars)})")
    ds = ds[list(variables)]
    for name in variables:
        check_velocity(
            ds[name],
            where,
            ("time", "latitude", "longitude"),
            "expected (time, [depth,] latitude, longitude)",
            optional=("depth",),
        )
    return select_covering(ds, request, where, lat="latitude", lon="longitude")


def _copernicus_file(
    piece: xr.Dataset, dataset_id: str, issued: np.datetime64 | None, history: str
) -> xr.Dataset:
    """One file's Dataset in the Copernicus layout, with CF-1.8 attributes."""
    data = {}
    for name, var in piece.data_vars.items():
        attrs = {"units": var.attrs["units"], "long_name": var.attrs.get("long_name", name)}
        if "standard_name" in var.attrs:
            attrs["standard_name"] = var.attrs["standard_name"]
        data[name] = (var.dims, var.values.astype(np.float32), attrs)
    roles = {"time": "time", "depth": "depth", "latitude": "lat", "longitude": "lon"}
    coords: dict[str, tuple[str | tuple[()], np.ndarray | np.datetime64, dict[str, str]]] = {
        dim: (dim, piece[dim].values, cf_coordinate_attrs(role))
        for dim, role in roles.items()
        if dim in piece.dims
    }
    if issued is not None:
        coords["forecast_reference_time"] = (
            (),
            issued.astype("datetime64[ns]"),
            {"standard_name": "forecast_reference_time", "long_name": "forecast issue time"},
        )
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"Copernicus Marine {dataset_id} currents",
        "source": f"Copernicus Marine Service, dataset {dataset_id}",
        "history": history,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _write(ds: xr.Dataset, path: Path) -> Path:
    """Write as Copernicus Marine does: float32 with NaN fill, time in hours since 1950."""
    encoding: dict[str, dict] = {
        str(name): {"dtype": "float32", "_FillValue": np.float32(np.nan)} for name in ds.data_vars
    }
    for name in ds.coords:
        encoding[str(name)] = {"_FillValue": None}  # CF 2.5.1: no fill on coordinates
    encoding["time"].update(
        units="hours since 1950-01-01 00:00:00", calendar="gregorian", dtype="f8"
    )
    if "forecast_reference_time" in ds.coords:
        encoding["forecast_reference_time"].update(
            units="seconds since 1970-01-01", calendar="gregorian", dtype="f8"
        )
    ds.to_netcdf(path, engine="netcdf4", encoding=encoding)
    return path
