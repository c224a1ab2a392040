"""The fetch command: ``safeswarm fetch hycom|copernicus``.

``safeswarm fetch hycom|copernicus --box LON0 LON1 LAT0 LAT1 --start ISO --end ISO --out
DIR`` (:mod:`safeswarm.ocean.fetch`): download HYCOM (OPeNDAP) or Copernicus Marine (its
toolbox) currents into files that the readers and the file world read; needs network access.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from safeswarm.cli._args import _at_least
from safeswarm.ocean.fetch import (
    COPERNICUS_VARIABLES,
    DEFAULT_DATASET_ID,
    HYCOM_URLS,
    FetchError,
    FetchRequest,
    Span,
    fetch_copernicus,
    fetch_hycom,
    parse_time,
)


def _fetch_request(args: argparse.Namespace) -> FetchRequest:
    """The request of ``fetch hycom`` / ``fetch copernicus`` from their common flags."""
    return FetchRequest(
        box=tuple(args.box),
        start=parse_time(args.start, "--start"),
        end=parse_time(args.end, "--end"),
        depth=args.depth,
        span=np.timedelta64(args.span_hours, "h"),
    )


def _fetch_progress(desc: str) -> Callable[[Sequence[Span]], tqdm]:
    return lambda spans: tqdm(spans, unit="file", desc=desc, file=sys.stderr)


def _fetched(prog: str, paths: list[Path], out: str) -> int:
    where = f" ({paths[0].name} .. {paths[-1].name})" if paths else ""
    print(f"{prog}: wrote {len(paths)} files to {out}{where}")
    return 0


def _cmd_fetch_hycom(args: argparse.Namespace) -> int:
    request = _fetch_request(args)
    paths = fetch_hycom(request, args.out, urls=tuple(args.url),
                        progress=_fetch_progress("hycom"))  # fmt: skip
    return _fetched(args.prog, paths, args.out)


def _cmd_fetch_copernicus(args: argparse.Namespace) -> int:
    request = _fetch_request(args)
    variables = None
    if args.variables is not None:
        names = tuple(n.strip() for n in args.variables.split(","))
        if len(names) != 2 or not all(names):
            raise FetchError(f"--variables: need two names U,V, got {args.variables!r}")
        variables = names
    issued = None if args.issued is None else parse_time(args.issued, "--issued")
    paths = fetch_copernicus(request, args.out, dataset_id=args.dataset_id, variables=variables,
                             issued=issued, progress=_fetch_progress("copernicus"))  # fmt: skip
    return _fetched(args.prog, paths, args.out)


def _add_fetch_window(parser: argparse.ArgumentParser) -> None:
    """The flags both sources share: box, window, output, depth and file span."""
    add = parser.add_argument
    add("--box", nargs=4, type=float, required=True, metavar=("LON0", "LON1", "LAT0", "LAT1"),
        help="lon/lat box [deg]: lon in -180..360 (either convention), lat in -90..90")  # fmt: skip
    add("--start", required=True, metavar="ISO", help="window start (UTC), e.g. 2022-04-01T00:00")
    add("--end", required=True, metavar="ISO", help="window end (UTC), not before the start")
    add("--out", required=True, metavar="DIR", help="directory of the files (made if missing)")
    add("--depth", type=float, metavar="M",
        help="depth [m]: the nearest level is fetched (default: the surface)")  # fmt: skip
    add("--span-hours", type=_at_least(1), default=24, metavar="H",
        help="hours of data per file, aligned on multiples since 1970 (default 24: one per "
             "UTC day)")  # fmt: skip


def _add_fetch(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="source", required=True, metavar="SOURCE")
    line = "HYCOM through its OPeNDAP server: HYCOM-layout files (open_hycom)"
    hycom = sub.add_parser("hycom", help=line, description=f"{line}; needs network access.")
    _add_fetch_window(hycom)
    hycom.add_argument(
        "--url",
        nargs="+",
        default=list(HYCOM_URLS),
        metavar="URL",
        help="OPeNDAP URL(s) holding water_u and water_v, one for both or one each "
        f"(default: {' '.join(HYCOM_URLS)}, GOMu0.04 expt_90.1m000)",
    )
    hycom.set_defaults(func=_cmd_fetch_hycom, prog=hycom.prog)
    line = ("Copernicus Marine through the copernicusmarine toolbox: Copernicus-layout files "
            "(open_copernicus, open_currents)")  # fmt: skip
    copernicus = sub.add_parser(
        "copernicus", help=line,
        description=f"{line}; needs network access and an account: the toolbox reads "
                    "COPERNICUSMARINE_SERVICE_USERNAME/PASSWORD or the file `copernicusmarine "
                    "login` writes.")  # fmt: skip
    _add_fetch_window(copernicus)
    add = copernicus.add_argument
    add(
        "--dataset-id",
        default=DEFAULT_DATASET_ID,
        metavar="ID",
        help=f"dataset (default {DEFAULT_DATASET_ID}); known: {', '.join(COPERNICUS_VARIABLES)}",
    )
    add(
        "--variables",
        metavar="U,V",
        help="its eastward,northward current variables (default: those of a known dataset)",
    )
    add("--issued", metavar="ISO",
        help="the forecast's issue time (UTC), written as forecast_reference_time")  # fmt: skip
    copernicus.set_defaults(func=_cmd_fetch_copernicus, prog=copernicus.prog)
