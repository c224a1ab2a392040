"""Every public exception of the toolkit derives from SafeswarmError (warnings from
SafeswarmWarning), the library defines them in safeswarm.errors only, and the command line
ends any of them with one line and exit status 2 (issue 29, item 5)."""

import importlib
import inspect
import pkgutil

import pytest

import safeswarm
import safeswarm.analysis
from safeswarm.cli import main
from safeswarm.errors import SafeswarmError, SafeswarmWarning, StudyError


def _public_exceptions():
    for package in (safeswarm, safeswarm.analysis):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            for name, obj in vars(module).items():
                if (
                    inspect.isclass(obj)
                    and issubclass(obj, BaseException)
                    and obj.__module__ == info.name
                    and not name.startswith("_")
                ):
                    yield info.name, obj


def test_every_public_exception_derives_from_the_base():
    found = list(_public_exceptions())
    assert len(found) >= 10
    stray = [
        f"{module}.{cls.__name__}"
        for module, cls in found
        if not issubclass(cls, (SafeswarmError, SafeswarmWarning))
    ]
    assert stray == []
    # the library's (the command line keeps its UsageError beside its parser, the analysis
    # its AnalysisError and FigureSkipped)
    library = [
        (m, c) for m, c in found if not m.startswith(("safeswarm.cli", "safeswarm.analysis"))
    ]
    outside = [f"{m}.{c.__name__}" for m, c in library]
    assert all(name.startswith("safeswarm.errors.") for name in outside), outside


def test_old_import_paths_and_builtin_bases_still_work():
    from safeswarm.experiment import StudyError as FromExperiment
    from safeswarm.experiment.worlds import MissingForecastError
    from safeswarm.filters.registry import FilterArgumentError, UnknownFilterError
    from safeswarm.ocean import OceanDataError, OutOfDomainError

    assert FromExperiment is StudyError
    for cls, builtin in (
        (StudyError, ValueError),
        (OceanDataError, ValueError),
        (OutOfDomainError, ValueError),
        (UnknownFilterError, ValueError),
        (FilterArgumentError, TypeError),
        (MissingForecastError, LookupError),
    ):
        assert issubclass(cls, SafeswarmError) and issubclass(cls, builtin)


def test_the_command_line_ends_a_toolkit_error_with_one_line(tmp_path, capsys):
    status = main(["analyse", str(tmp_path / "nothing-here"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("safeswarm analyse: ")


@pytest.mark.parametrize("cls", [SafeswarmError, StudyError])
def test_a_program_catches_the_base(cls):
    with pytest.raises(SafeswarmError):
        raise cls("refused")
