"""HYCOM surface currents from its OPeNDAP server into files ``open_hycom`` reads.

:func:`fetch_hycom` opens the HYCOM THREDDS server's OPeNDAP endpoints lazily with xarray
(netCDF-C's DAP client), selects the box, the window and one depth level *before* anything
is downloaded (:mod:`safeswarm.ocean.fetch.request` says which nodes), then loads and
writes one file per span in the HYCOM layout of
:func:`~safeswarm.ocean.synthetic.products.to_hycom_netcdf`: ``water_u``, ``water_v`` on
(time, depth, lat, lon), stored as int16 with scale_factor 0.001 and _FillValue -30000
like the server's own data (so the values read back are the server's, to the bit), time
in hours since 2000-01-01, CF-1.8 attributes; named ``hycom_<span start>.nc``.

HYCOM's grids differ in their longitude convention: GOMu0.04 uses -98..-76.4, the global
GLBy0.08 and ESPC grids 0..360; the box may be given in either (see ``longitude_runs``).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np
import xarray as xr

from safeswarm.ocean.fetch.request import (
    FetchError,
    FetchRequest,
    Progress,
    cf_coordinate_attrs,
    check_velocity,
    every,
    now_utc,
    select_covering,
    write_spans,
)
from safeswarm.ocean.readers import open_hycom
from safeswarm.ocean.synthetic.products import to_hycom_netcdf

__all__ = ["ESPC_URLS", "GOFS31_URL", "GOMU_URL", "HYCOM_URLS", "fetch_hycom"]

# The endpoints are those of the HYCOM THREDDS server's catalog
# (https://tds.hycom.org/thredds/catalog.html), as public code that reads them uses them;
# the coverage dates are those it documents. None could be opened from here (no network).

#: HYCOM GOMu0.04 expt_90.1m000: Gulf of Mexico, 1/25 degree, hourly, 40 depth levels,
#: lon -98..-76.4, lat 18.09..31.96, from 2019-01-01 (the study's truth product,
#: https://www.hycom.org/data/gomu0pt04/expt-90pt1m000): the aggregation of its hindcasts.
GOMU_URL = "https://tds.hycom.org/thredds/dodsC/GOMu0.04/expt_90.1m000"
#: HYCOM GOFS 3.1 global analysis GLBy0.08 expt_93.0: 3-hourly, lon 0..360, 2018-12-04 to
#: 2024-09-04.
GOFS31_URL = "https://tds.hycom.org/thredds/dodsC/GLBy0.08/expt_93.0"
#: HYCOM ESPC-D-V02, the global analysis after GOFS 3.1 (from 2024-08-10), lon 0..360,
#: which serves each velocity component at its own endpoint: water_u at u3z, water_v at v3z.
ESPC_URLS = (
    "https://tds.hycom.org/thredds/dodsC/ESPC-D-V02/u3z",
    "https://tds.hycom.org/thredds/dodsC/ESPC-D-V02/v3z",
)
#: What :func:`fetch_hycom` opens by default: the Gulf of Mexico product. Its time axis
#: must increase strictly; should an aggregation repeat time stamps, the per-year
#: aggregations ``GOMU_URL + "/data/hindcasts/2022"`` (and likewise) serve the same data.
HYCOM_URLS = (GOMU_URL,)


def fetch_hycom(
    request: FetchRequest,
    out: str | os.PathLike[str],
    urls: Sequence[str] = HYCOM_URLS,
    progress: Progress = every,
) -> list[Path]:
    """Fetch HYCOM currents over OPeNDAP into HYCOM-layout files, one per span, under ``out``.

    Parameters
    ----------
    request
        Box, window, depth and file span.
    out
        The directory of the files (made when the first one is written).
    urls
        OPeNDAP URLs (or local NetCDF paths) that hold water_u and water_v on (time,
        depth, lat, lon): one that holds both (:data:`GOMU_URL`, :data:`GOFS31_URL`) or
        one each (:data:`ESPC_URLS`).
    progress
        Wraps the list of spans to download, e.g. in a tqdm progress bar.

    Returns
    -------
    list of pathlib.Path
        The files written, in time order.

    Raises
    ------
    FetchError
        If a URL cannot be opened or read (with the URL and the hint that fetching needs
        network access), the variables are missing or not in the HYCOM layout, the
        dataset does not cover the request, or a file does not read back.
    """
    where = ", ".join(urls)
    with ExitStack() as stack:
        window, runs, lon = select_covering(_hycom_variables(urls, stack), request, where)
        history = f"{now_utc()} safeswarm fetch hycom: {request.describe()} from {where}"
        return write_spans(
            window,
            runs,
            out,
            span=request.span,
            prefix="hycom",
            load=lambda part: _load(part, where),
            build=lambda piece: _hycom_file(piece, lon, where, history),
            write=to_hycom_netcdf,
            read=open_hycom,
            progress=progress,
        )


def _hycom_variables(urls: Sequence[str], stack: ExitStack) -> xr.Dataset:
    """water_u and water_v from the URLs (one may hold both, or each its own), lazily."""
    if not urls:
        raise FetchError("no URL given")
    found: dict[str, list[tuple[str, xr.DataArray]]] = {"water_u": [], "water_v": []}
    for url in urls:
        ds = stack.enter_context(_opendap(url))
        for name, hits in found.items():
            if name in ds.data_vars:
                hits.append((url, ds[name].reset_coords(drop=True)))
    for name, hits in found.items():
        if len(hits) != 1:
            where = ", ".join(u for u, _ in hits) if hits else f"none of {', '.join(urls)}"
            raise FetchError(f"{name}: expected in exactly one of the URLs, found in {where}")
    (u_url, u), (v_url, v) = found["water_u"][0], found["water_v"][0]
    dims = ("time", "depth", "lat", "lon")
    for url, var in ((u_url, u), (v_url, v)):
        check_velocity(var, url, dims, "the HYCOM layout is (time, depth, lat, lon)")
    try:
        return xr.merge([u, v], join="exact", combine_attrs="drop")
    except ValueError as err:
        raise FetchError(f"{u_url} and {v_url}: water_u and water_v differ in grid: {err}") from err


def _opendap(url: str) -> xr.Dataset:
    """One OPeNDAP URL (or local file), opened lazily."""
    said: list[str] = []
    try:
        with _library_stderr(said):
            return xr.open_dataset(url, engine="netcdf4")
    except OSError as err:
        raise _network_error(url, err, said) from err


def _load(part: xr.Dataset, url: str) -> xr.Dataset:
    """``part`` downloaded: one DAP request per variable and run of the selection."""
    said: list[str] = []
    try:
        with _library_stderr(said):
            return part.load()
    except (OSError, RuntimeError) as err:  # RuntimeError: netCDF-C's "NetCDF: DAP failure"
        raise _network_error(url, err, said) from err


def _network_error(url: str, err: Exception, said: list[str]) -> FetchError:
    detail = " ".join(" ".join(said).split())
    return FetchError(
        f"cannot read {url}: {err}{f' ({detail})' if detail else ''}; fetching needs network "
        f"access to the HYCOM server (or a reachable OPeNDAP URL given with --url)"
    )


@contextmanager
def _library_stderr(collected: list[str]) -> Iterator[None]:
    """Collect what C libraries (netCDF-C's DAP client) print on file descriptor 2.

    The text, stripped, is appended to ``collected`` when the block ends: for the message
    if the block raised; if not, it is also printed again as it came.
    """
    with tempfile.TemporaryFile() as sink:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode(errors="replace").strip()
            collected.append(text)
            if text and not failed:
                print(text, file=sys.stderr)


def _hycom_file(piece: xr.Dataset, lon: np.ndarray, where: str, history: str) -> xr.Dataset:
    """One file's Dataset in the HYCOM layout, with CF-1.8 attributes."""
    words = {"water_u": ("eastward", "Eastward"), "water_v": ("northward", "Northward")}
    data = {
        name: (
            ("time", "depth", "lat", "lon"),
            piece[name].values,
            {"units": "m/s", "standard_name": f"{word}_sea_water_velocity",
             "long_name": f"{title} Water Velocity"},
        )
        for name, (word, title) in words.items()
    }  # fmt: skip
    coords = {
        "time": ("time", piece["time"].values, cf_coordinate_attrs("time")),
        "depth": ("depth", piece["depth"].values.astype(np.float64), cf_coordinate_attrs("depth")),
        "lat": ("lat", piece["lat"].values.astype(np.float64), cf_coordinate_attrs("lat")),
        "lon": ("lon", lon, cf_coordinate_attrs("lon")),
    }
    attrs = {
        "Conventions": "CF-1.8",
        "title": "HYCOM ocean currents at one depth level",
        "source": f"HYCOM, OPeNDAP {where}",
        "history": history,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)
