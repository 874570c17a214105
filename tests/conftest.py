"""Shared fixtures: the C reference of Appendix A and the real recordings."""
import os
import shutil
from pathlib import Path

import pytest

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
