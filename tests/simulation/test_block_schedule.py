"""The loop runs in short blocks while a decision beside it may still reach it and in long ones
after (OnlinePipeline.block_steps): the results do not depend on the block schedule, nor on
whether the log is kept in memory or streamed."""
from __future__ import annotations

import numpy as np
import pytest

from palpate.simulation import online as online_module
from palpate.simulation.closed_loop import simulate


def _fixed_blocks(monkeypatch):
    """Every block of BLOCK_STEPS steps, as before the schedule adapted."""
    monkeypatch.setattr(online_module.OnlinePipeline, "block_steps",
                        lambda self, s: online_module.BLOCK_STEPS)


CASES = {
    # dither contact detection feeds the trigger back; noise on the currents and the force
    "dither-5.2.2": dict(simulation__steps=30_000, plant__current_noise=1e-3,
                         plant__force_noise=1e-3, simulation__seed=7),
    # deformation detection with a countermeasure (hold) on clay
    "clay-6.2": dict(simulation__steps=30_000),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_signals_and_summary_do_not_depend_on_the_block_schedule(name, monkeypatch):
    adaptive = simulate(name, progress=False, **CASES[name])
    chunks = []
    streamed = simulate(name, progress=False,  # (a chunk is a view of a reused buffer)
                        sink=lambda c: chunks.append({k: v.copy() for k, v in c.items()}),
                        **CASES[name])
    with monkeypatch.context() as m:
        _fixed_blocks(m)
        fixed = simulate(name, progress=False, **CASES[name])
    # the decision came early enough for long blocks to follow it
    end = CASES[name]["simulation__steps"] * adaptive.scenario.simulation.sample_time
    decided = (adaptive.summary["contact"]["declared_time"] if name.startswith("dither")
               else adaptive.summary["countermeasure"]["time"])
    assert decided is not None and decided < end - online_module.OPEN_BLOCK_STEPS \
        * adaptive.scenario.simulation.sample_time
    assert adaptive.summary == fixed.summary == streamed.summary
    assert set(adaptive.signals) == set(fixed.signals)
    for key in adaptive.signals:
        np.testing.assert_array_equal(adaptive.signals[key], fixed.signals[key], err_msg=key)
        joined = np.concatenate([c[key] for c in chunks])
        np.testing.assert_array_equal(adaptive.signals[key], joined, err_msg=key)


def test_blocks_lengthen_once_no_decision_can_reach_the_loop():
    from palpate.core.simulation import layout as L
    from palpate.scenario.schema import load_scenario
    from palpate.simulation.closed_loop import kernel_parameters

    sc = load_scenario("dither-5.2.2")
    pipe = online_module.OnlinePipeline(sc, kernel_parameters(sc))
    s = np.zeros(L.N_STATE)
    assert pipe.block_steps(s) == online_module.BLOCK_STEPS  # the contact is pending
    s[L.S_TRIGGER] = 1.0
    assert pipe.block_steps(s) == online_module.OPEN_BLOCK_STEPS

    sc = load_scenario("clay-6.2")
    p = kernel_parameters(sc)
    pipe = online_module.OnlinePipeline(sc, p)
    s = np.zeros(L.N_STATE)
    assert p[L.P_COUNTERMEASURE] != 0
    assert pipe.block_steps(s) == online_module.BLOCK_STEPS  # the countermeasure may start
    p[L.P_COUNTERMEASURE_ACTIVE] = 1.0
    assert pipe.block_steps(s) == online_module.OPEN_BLOCK_STEPS


def test_the_summary_sums_in_fixed_segments():
    """Stats gives the same RMS however the values are cut into chunks."""
    from palpate.simulation.summary import Stats

    x = np.random.default_rng(11).standard_normal(3 * Stats.SEGMENT + 123) * 1e-3
    whole = Stats()
    whole.feed(x)
    cuts = np.sort(np.random.default_rng(12).choice(len(x), 40, replace=False))
    pieces = Stats()
    for part in np.split(x, cuts):
        pieces.feed(part)
    assert whole.result() == pieces.result()
    assert whole.result()["rms"] == pytest.approx(float(np.sqrt(np.mean(x * x))), rel=1e-13)
    assert whole.result()["max_abs"] == float(np.max(np.abs(x)))
