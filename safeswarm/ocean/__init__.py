"""Ocean currents: the CurrentField protocol, analytic flows, gridded fields and readers."""

from safeswarm.ocean.analytic import (
    AnalyticFlow,
    DoubleGyre,
    Highway,
    MovingEddy,
    SteadyVortex,
    UniformFlow,
)
from safeswarm.ocean.base import CurrentField, Domain, OutOfDomainError
from safeswarm.ocean.cf_currents import open_currents
from safeswarm.ocean.forecasts import DAILY_AT_NOON_UTC, IssuedForecast, IssueSchedule
from safeswarm.ocean.gridded import GridField, LonLatGridField, sample_on_grid, to_posix_seconds
from safeswarm.ocean.readers import OceanDataError, open_copernicus, open_hycom
from safeswarm.ocean.synthetic import (
    SyntheticGulf,
    stored_copernicus,
    stored_hycom,
    to_copernicus_netcdf,
    to_hycom_netcdf,
)

__all__ = [
    "DAILY_AT_NOON_UTC",
    "AnalyticFlow",
    "CurrentField",
    "Domain",
    "DoubleGyre",
    "GridField",
    "Highway",
    "IssueSchedule",
    "IssuedForecast",
    "LonLatGridField",
    "MovingEddy",
    "OceanDataError",
    "OutOfDomainError",
    "SteadyVortex",
    "SyntheticGulf",
    "UniformFlow",
    "open_copernicus",
    "open_currents",
    "open_hycom",
    "sample_on_grid",
    "stored_copernicus",
    "stored_hycom",
    "to_copernicus_netcdf",
    "to_hycom_netcdf",
    "to_posix_seconds",
]
