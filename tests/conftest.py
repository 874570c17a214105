"""Shared fixtures (the C reference of Appendix A, the real recordings) and the one marker
for optional extras.

A test that needs an optional package is marked ``@pytest.mark.extra("NAME")`` (a module:
``pytestmark = pytest.mark.extra("NAME")``); where the module must be imported at collection
(hypothesis' decorators), :func:`import_extra` does it.  Either way a missing extra skips
with the same reason, naming what to install, and never fails.
"""
import importlib.util
import os
import shutil
from pathlib import Path

import pytest

#: Optional extras of the tests: marker name -> (importable module, pip requirement).
EXTRAS = {
    "psycopg": ("psycopg", "psycopg[binary]"),
    "selenium": ("selenium", "selenium"),
    "dask": ("distributed", "dask[distributed]"),
    "hypothesis": ("hypothesis", "hypothesis"),
    "numpydoc": ("numpydoc", "numpydoc"),
    "padasip": ("padasip", "padasip"),
}


def _missing_reason(name: str) -> str:
    module, requirement = EXTRAS[name]
    return (f"optional extra '{name}' is not installed (module {module}; "
            f"pip install '{requirement}', or pip install -e '.[test]')")


def import_extra(name: str, submodule: str | None = None):
    """The module of the optional extra ``name`` (or its ``submodule``), or skip the calling
    test module with the marker's reason."""
    module = EXTRAS[name][0]
    return pytest.importorskip(f"{module}.{submodule}" if submodule else module,
                               reason=_missing_reason(name))


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "extra(*names): needs the optional extras NAMES (conftest.EXTRAS); skipped "
        "with a reason when one is missing")


def pytest_runtest_setup(item):
    for marker in item.iter_markers("extra"):
        for name in marker.args:
            if name not in EXTRAS:
                raise pytest.UsageError(f"unknown extra {name!r} (conftest.EXTRAS)")
            if importlib.util.find_spec(EXTRAS[name][0]) is None:
                pytest.skip(_missing_reason(name))

from palpate.simulation.reference import find_reference_source


@pytest.fixture(scope="session")
def reference_source():
    src = find_reference_source()
    if src is None:
        pytest.skip("../shared/reference/thesis_appendix_a.c not found (set PALPATE_SHARED)")
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed: cannot build the Appendix A reference")
    return src


@pytest.fixture(scope="session")
def data_dir():
    root = Path(os.environ.get("PALPATE_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
    if not root.is_dir():
        pytest.skip(f"real recordings not found at {root} (set PALPATE_DATA)")
    return root
