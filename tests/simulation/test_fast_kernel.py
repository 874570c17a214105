"""The fast kernel (``simulation.kernel = "fast"``) against the exact one (issue 14).

The fast kernel is the same template with other arithmetic (rotation-recurrence oscillators,
a shared ln δ, multiplications by inverse masses, NaN-safe fastmath).  The loop amplifies
rounding (one ulp of the stiffness moves hc-7.4.2's λ̂ by 2.2e-10 of its range), so the bounds
are: every logged signal within 1e-7 of that signal's max-abs, the summary estimates within
1e-7 relative, and every discrete decision on the same step.
"""
import io
import math

import numpy as np
import pytest
from numba import njit

from palpate import simulate
from palpate.simulation.compilation import NOTICE, compile_notice
from palpate.core.simulation import layout as L
from palpate.core.simulation.arithmetic_fast import FASTMATH
from palpate.core.simulation.closed_loop import kernel_for, switches_of
from palpate.errors import ScenarioError
from palpate.scenario.schema import load_scenario, presets
from palpate.simulation.parameters import environment_arrays, initial_state, kernel_parameters

RTOL = 1e-7
#: Logged 0/1 flags (discrete decisions).
DISCRETE = ("contact",)
#: Logged values set at an event (the contact position): the event is on the same row.
HELD = ("x_contact",)


def _horizon(run):
    """Rows before the slave has left the material for good: the first row after the last event
    where the RFOB force is at rounding level (1e-6 of its peak).  Past it (rupture-1.3.2
    retracts the slave) the in-loop contact flag, the listing's ``deltaX > 0 && eFs_ext > 0``
    with a stale deltaX, and the estimators run on rounding noise: one ulp of the stiffness
    changes them in the exact kernel itself (see the test below)."""
    t, f = run.signals["time"], run.signals["f_slave_rfob"]
    events = [e["time"] for e in run.summary["events"]]
    if not events:
        return len(t)
    peak = np.max(np.abs(f[np.isfinite(f)]), initial=0.0)
    free = np.flatnonzero((t > max(events)) & (np.abs(f) < 1e-6 * peak))
    return int(free[0]) if free.size else len(t)


def _compare(exact, fast):
    assert set(exact.signals) == set(fast.signals)
    h = _horizon(exact)
    for name, a in exact.signals.items():
        b = fast.signals[name]
        assert a.shape == b.shape, name
        a, b = a[:h], b[:h]
        if name in DISCRETE:
            np.testing.assert_array_equal(b, a, err_msg=name)
            continue
        if name in HELD:
            np.testing.assert_array_equal(b != 0.0, a != 0.0, err_msg=name)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), name
        ok = np.isfinite(a)
        scale = np.max(np.abs(a[ok]), initial=0.0)
        err = np.max(np.abs(b[ok] - a[ok]), initial=0.0)
        assert err <= RTOL * scale, f"{name}: {err:.3g} > {RTOL} x {scale:.3g}"
    se, sf = exact.summary, fast.summary
    if h < len(exact.signals["time"]):  # the final estimates are past the horizon
        assert all(e["time"] < exact.signals["time"][h] for e in se["events"])
    for key, value in (se["estimate"].items() if h == len(exact.signals["time"]) else ()):
        if value is None:
            assert sf["estimate"][key] is None, key
        else:
            assert sf["estimate"][key] == pytest.approx(value, rel=RTOL, abs=0.0), key
    # discrete decisions: the contact (trigger, declaration), events, countermeasure
    for key in ("time", "declared_time", "window_time"):
        assert sf["contact"].get(key) == se["contact"].get(key), key
    assert [(e.get("type"), e.get("time")) for e in sf["events"]] == \
        [(e.get("type"), e.get("time")) for e in se["events"]]
    assert sf.get("countermeasure") == se.get("countermeasure")


@pytest.mark.parametrize("name", sorted(presets()))
def test_fast_kernel_matches_exact_on_every_preset(name):
    exact = simulate(name, progress=False)
    fast = simulate(name, progress=False, simulation__kernel="fast")
    assert fast.scenario.simulation.kernel == "fast"
    _compare(exact, fast)


def test_fast_kernel_matches_exact_over_a_million_steps():
    over = dict(simulation__steps=1_000_000, simulation__log_every=100)
    exact = simulate("appendix-a", progress=False, **over)
    fast = simulate("appendix-a", progress=False, simulation__kernel="fast", **over)
    _compare(exact, fast)
    # the operator's cosine ran for ~86 s of contact: the recurrence was reseeded throughout
    assert exact.summary["contact"]["time"] < 2.0


def test_fast_kernel_options_beyond_the_listing():
    """Noise, friction, ripple, the slave dither and the sine profile through the fast
    arithmetic: same decisions, signals within the bound."""
    over = dict(plant__coulomb_friction=0.3, plant__viscous_friction=2.0,
                plant__ripple_amplitude=0.01, plant__current_noise=1e-3,
                plant__force_noise=1e-3, operator__profile="sine", operator__frequency=1.5,
                simulation__steps=40000)
    exact = simulate("kv-7.4.1", progress=False, **over)
    fast = simulate("kv-7.4.1", progress=False, simulation__kernel="fast", **over)
    _compare(exact, fast)


def test_inlined_atan():
    """The fast kernel's atan (error-dependent forgetting, 4.23): within 2 ulp of numpy's over
    twenty decades, and libm's special values (compiled with the fast kernel's flags)."""
    from palpate.core.simulation.arithmetic_fast import atan

    @njit(fastmath=set(FASTMATH))
    def many(x, out):
        for i in range(x.size):
            out[i] = atan(x[i])

    rng = np.random.default_rng(14)
    x = np.concatenate([rng.uniform(-3.0, 3.0, 50_000),
                        10.0 ** rng.uniform(-10.0, 10.0, 50_000) * rng.choice([-1.0, 1.0], 50_000)])
    out = np.empty_like(x)
    many(x, out)
    ref = np.arctan(x)
    assert np.all(np.abs(out - ref) <= 2 * np.spacing(np.abs(ref)))
    special = np.array([np.nan, np.inf, -np.inf, 0.0])
    out = np.empty_like(special)
    many(special, out)
    np.testing.assert_array_equal(out, np.arctan(special))


def _correctly_rounded(fn, x):
    """``fn`` (a decimal method name) of each float of ``x``, 40 digits, rounded to float."""
    from decimal import Decimal, localcontext
    with localcontext() as ctx:
        ctx.prec = 40
        return np.array([float(getattr(Decimal(float(v)), fn)()) for v in x])


def test_inlined_exp_and_log():
    """The fast kernel's exp and ln (no libm call in the loop): within 1 ulp of the correctly
    rounded value (40-digit decimal reference) over the normal, huge, subnormal and near-1
    ranges, compiled with the fast kernel's flags; special values as numpy."""
    from palpate.core.simulation.arithmetic_fast import exp, ln

    @njit(fastmath=set(FASTMATH))
    def many(f, x, out):
        for i in range(x.size):
            out[i] = f(x[i])

    rng = np.random.default_rng(1414)
    cases = [(exp, "exp", rng.uniform(-40.0, 40.0, 2000)),
             (exp, "exp", rng.uniform(512.0, 709.78, 500)),  # scaled, near overflow
             (exp, "exp", rng.uniform(-745.0, -512.0, 500)),  # scaled, subnormal results
             (exp, "exp", rng.uniform(-1e-17, 1e-17, 200)),
             (ln, "ln", np.exp(rng.uniform(-700.0, 700.0, 2000))),
             (ln, "ln", rng.uniform(1.0 - 1.0 / 16.0, 1.0 + 1.0 / 15.0, 1000)),  # near 1
             (ln, "ln", rng.uniform(1e-320, 2.2e-308, 300))]  # subnormal
    for f, name, x in cases:
        out = np.empty_like(x)
        many(f, x, out)
        ref = _correctly_rounded(name, x)
        assert np.all(np.abs(out - ref) <= np.spacing(np.abs(ref))), name
    special = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-300, 709.79, 800.0, -746.0,
                        -1e4, 1e4])
    out = np.empty_like(special)
    many(exp, special, out)
    with np.errstate(over="ignore"):
        np.testing.assert_array_equal(out, np.exp(special))
    special = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, -1.0, 1.0])
    out = np.empty_like(special)
    many(ln, special, out)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.testing.assert_array_equal(out, np.log(special))
    ends = np.array([5e-324, np.finfo(float).max])  # the least subnormal, the largest double
    out = np.empty_like(ends)
    many(ln, ends, out)
    ref = _correctly_rounded("ln", ends)
    assert np.all(np.abs(out - ref) <= np.spacing(np.abs(ref)))


def test_exp_and_log_tables_are_generated():
    """The literal tables of the fast exp and log are what their generator computes."""
    from palpate.core.simulation import arithmetic_tables as T
    assert T.generate() == (T.EXP_SBITS, T.EXP_TAIL, T.LOG_INVC, T.LOG_LOGC)


def test_fast_kernel_keeps_nan():
    """No nnan/ninf: a NaN in the state reaches the logged signals (the divergence check of
    a block can see it)."""
    assert not FASTMATH & {"nnan", "ninf", "fast"}
    sc = load_scenario("appendix-a", {"simulation.steps": 200})
    p, s = kernel_parameters(sc), initial_state(sc)
    s[L.S_XS_RES] = math.nan
    log = np.zeros((20, L.N_LOG))
    env_p, env_s = environment_arrays(sc)
    kern = kernel_for(switches_of(p), kernel="fast")
    rows = kern(p, s, 0, 200, log, 0, np.empty((0, 3)), np.zeros(1), np.zeros(1),
                np.empty((0, L.N_TRACE)), env_p, env_s)
    assert rows == 20
    assert np.isnan(log[:, L.L_X_SLAVE]).all()
    assert np.isnan(s[L.S_XS_RES])


def test_kernel_key_is_checked():
    assert load_scenario("appendix-a").simulation.kernel == "exact"
    with pytest.raises(ScenarioError, match="simulation.kernel"):
        load_scenario("appendix-a", {"simulation.kernel": "quick"})
    with pytest.raises(ValueError, match="not one of"):
        kernel_for(switches_of(kernel_parameters(load_scenario("appendix-a"))),
                   kernel="quick")


def test_compile_notice_is_printed_once_while_compiling(monkeypatch):
    import palpate.simulation.compilation
    monkeypatch.setattr(palpate.simulation.compilation, "_shown", False)
    out = io.StringIO()

    @njit
    def first(x):
        return x + 1.0

    @njit
    def second(x):
        return x * 2.0

    with compile_notice(stream=out, enabled=True):
        first(1.0)
        second(1.0)
    assert out.getvalue() == NOTICE + "\n"
    silent = io.StringIO()
    with compile_notice(stream=silent, enabled=False):
        first(2.0)
    assert silent.getvalue() == ""


def test_past_the_horizon_one_ulp_changes_the_exact_kernel_too():
    """Why the comparison above stops at :func:`_horizon`: the exact kernel with the stiffness
    one ulp away flips the contact flag and moves the estimate by more than 1e-7 past it, while
    it agrees before it and every event stays on its step."""
    sc = load_scenario("rupture-1.3.2")
    a = simulate(sc)
    b = simulate(sc.with_overrides(**{"environment.stiffness":
                                      float(np.nextafter(sc.environment.stiffness, np.inf))}))
    flipped = a.signals["contact"] != b.signals["contact"]
    h = _horizon(a)
    assert h < len(flipped) and flipped[h:].any() and not flipped[:h].any()
    # past the horizon the in-loop estimator runs on rounding noise: 1e-7 cannot hold there
    fa, fb = a.signals["f_hat"], b.signals["f_hat"]
    assert np.max(np.abs(fa[:h] - fb[:h])) <= RTOL * np.max(np.abs(fa[:h]))
    assert np.max(np.abs(fa[h:] - fb[h:])) > RTOL * np.max(np.abs(fa))
    assert [(e["type"], e["time"]) for e in a.summary["events"]] == \
        [(e["type"], e["time"]) for e in b.summary["events"]]
