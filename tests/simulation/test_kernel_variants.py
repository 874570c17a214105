"""The compile-time hooks of the closed-loop template: variant kernels replace a section or the
per-block check, and the bit-exact "listing" kernel cannot be altered."""
import math

import numpy as np
import pytest
from numba import njit

from palpate.core.simulation import layout as L
from palpate.core.models.elastoplastic import EP_NPARAMS, EP_NSTATE
from palpate.core.simulation.closed_loop import kernel_for, respecialise, switches_of
from palpate.core.simulation.closed_loop import sections
from palpate.scenario.schema import load_scenario
from palpate.simulation.closed_loop import initial_state, kernel_parameters


def _run(kern, sc, cuts):
    p, s = kernel_parameters(sc), initial_state(sc)
    log = np.empty((cuts[-1], L.N_LOG))
    row = 0
    for i0, i1 in zip(cuts[:-1], cuts[1:]):
        row = kern(p, s, i0, i1 - i0, log, row, np.empty((0, 3)), np.zeros(1), np.zeros(1),
                   np.empty((0, L.N_TRACE)), np.zeros(EP_NPARAMS), np.zeros(EP_NSTATE))
    return p, log[:row]


@njit(inline="always")
def _record_rows(p, s, log, row0, row):
    # a per-block check may look at the state and the rows of the block; this one records
    p[L.P_COUNTERMEASURE_FORCE] += row - row0


def test_variant_kernels_replace_a_section_and_the_block_check():
    sc = load_scenario("appendix-a", {"simulation.steps": 3000, "simulation.log_every": 1})
    switches = switches_of(kernel_parameters(sc))
    _, ref = _run(kernel_for(switches), sc, [0, 3000])
    # the same arithmetic through a respecialised section, and a per-block check: the same run,
    # bit for bit, and the check saw every block's rows
    variant = kernel_for(switches, "test-same-math",
                         {"motor": respecialise(sections.motor, math=math),
                          "block_check": _record_rows})
    p, got = _run(variant, sc, [0, 1000, 2500, 3000])
    np.testing.assert_array_equal(got, ref)
    assert p[L.P_COUNTERMEASURE_FORCE] == 3000
    with pytest.raises(ValueError, match="bit-exact"):
        kernel_for(switches, replace={"block_check": _record_rows})


@pytest.mark.parametrize("preset,changes,extras", [
    ("appendix-a", {}, 0),                                   # the listing
    ("dither-5.2.2", {}, 1),                                 # options, ideal plant
    ("dither-5.2.2", {"plant.force_noise": 0.05}, 3),        # and an imperfect plant
    ("kv-7.4.1", {"plant.encoder_resolution": 1e-7}, 3),
    ("kv-7.4.1", {"plant.coulomb_friction": 0.1}, 3),
])
def test_imperfect_plant_is_a_switch_of_its_own(preset, changes, extras):
    # the code of noise, friction, ripple and quantisation is compiled only where a run uses it
    from palpate.core.simulation.closed_loop import EXTRAS_PLANT
    sw = switches_of(kernel_parameters(load_scenario(preset, changes)))
    assert sw[-1] == extras
    kern = kernel_for(sw)  # lazy: nothing is compiled
    assert kern.py_func.__globals__["SW_PLANT"] == bool(extras & EXTRAS_PLANT)
    assert kern.py_func.__name__.split("_x")[1].startswith(f"{extras}_")


def test_ideal_plant_kernel_gives_the_same_run_as_the_full_one():
    # the switch only removes code: an ideal-plant run through the kernel with the plant code
    # compiled in (its options at zero) is the same run, bit for bit
    from palpate.core.simulation.closed_loop import EXTRAS_PLANT
    sc = load_scenario("kv-7.4.1", {"simulation.steps": 3000, "simulation.log_every": 1})
    sw = switches_of(kernel_parameters(sc))
    assert sw[-1] == 1
    _, ref = _run(kernel_for(sw), sc, [0, 3000])
    full = sw[:-1] + (sw[-1] | EXTRAS_PLANT,)
    _, got = _run(kernel_for(full), sc, [0, 1234, 3000])
    np.testing.assert_array_equal(got, ref)
