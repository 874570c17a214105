"""The layout by capability: the module paths before it still import (the same module, with a
DeprecationWarning naming the new path), and palpate's own modules use only the new ones."""
import importlib
import pkgutil
import subprocess
import sys

import pytest

import palpate
from palpate import _moved


@pytest.mark.parametrize("old", sorted(_moved.MOVED))
def test_an_old_path_is_the_new_module_with_a_warning(old, monkeypatch):
    new = _moved.MOVED[old]
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=rf"{old} is deprecated: it is now {new}") as rec:
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    assert module.__name__ == new and module.__spec__.name == new
    assert rec[0].filename == __file__  # the warning points at the importer


def test_old_submodules_and_from_imports():
    for old in ("palpate.commands.simulate", "palpate.core.rls.step",
                "palpate.core.simulator.template"):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning):
            module = importlib.import_module(old)
        assert module is importlib.import_module(_moved.new_path(old))
    sys.modules.pop("palpate.estimators", None)
    with pytest.warns(DeprecationWarning):
        from palpate.estimators import KelvinVoigtRLS
    from palpate.estimation import KelvinVoigtRLS as new
    assert KelvinVoigtRLS is new
    sys.modules.pop("palpate.io", None)
    vars(palpate).pop("io", None)  # set by an earlier import of palpate.io
    with pytest.warns(DeprecationWarning):
        assert palpate.io.write_signals is importlib.import_module(
            "palpate.recordings.io").write_signals


def test_same_path_packages_keep_the_former_modules_public_names():
    from palpate.detection import detectors
    from palpate.scenario import schema
    from palpate.simulation import closed_loop
    assert palpate.simulation.summarize is closed_loop.summarize
    assert palpate.detection.force_onset is detectors.force_onset
    assert palpate.scenario.parse_value is schema.parse_value
    assert palpate.cli.main is importlib.import_module("palpate.cli.entry").main
    with pytest.raises(AttributeError):
        palpate.simulation._size  # noqa: B018  (private names are not forwarded)
    with pytest.raises(AttributeError):
        palpate.simulation.no_such_name  # noqa: B018


def test_no_module_of_palpate_imports_an_old_path():
    names = [m.name for m in pkgutil.walk_packages(palpate.__path__, "palpate.")
             if not m.name.endswith("__main__")]
    assert len(names) > 90
    code = ("import importlib, sys\n"
            "from palpate._moved import MOVED\n"
            f"for n in {names!r}: importlib.import_module(n)\n"
            "old = sorted(set(sys.modules) & set(MOVED))\n"
            "assert not old, old\n")
    proc = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_the_finder_answers_for_old_paths_only():
    assert _moved.new_path("palpate.estimation.recursive") is None
    assert _moved.new_path("palpate.commands.db") == "palpate.cli.commands.db"
    assert _moved.new_path("palpate.core.rlsx") is None
    assert _moved.new_path("numpy") is None
    assert sys.meta_path.count(_moved._FINDER) == 1
