"""The library's double-stage estimator against the compiled Appendix A listing.

The C program is run with one logged row per step (COUNT = 1); its own estimator inputs
(the penetration deltaX, the pseudo-derivative velocity and the RFOB force) are replayed
through :class:`palpate.estimation.recursive.HuntCrossleyDoubleStage` with the listing's settings,
and the estimates must be the listing's bit for bit, for every KL_EST x N_EST.
"""
import numpy as np
import pytest

from palpate.estimation.recursive import HuntCrossleyDoubleStage
from palpate.simulation.reference import compile_reference, run_reference

STAGES = ["appendix-basic", "standard", "fixed"]
#: Contact at 0.47 s (X_ENV = 5 mm); 0.23 s of estimation.
RUN = {"STEP": 7000, "COUNT": 1, "X_ENV": 0.005}


def listing_estimator(stage1, stage2, forgetting="error-dependent", beta=0.99):
    """The listing's estimator settings (Appendix A constants), stated explicitly."""
    return HuntCrossleyDoubleStage(
        stage1=stage1, stage2=stage2, forgetting=forgetting, forgetting_factor=beta,
        alpha1=0.05, alpha2=500.0, alpha3=2.0, initial_stiffness=1e3, initial_damping=1e2,
        initial_exponent=1.5, initial_covariance=100.0, exponent_initial_covariance=0.001,
        anti_windup="none", min_penetration=0.0, min_force=0.0, min_exponent=1.0,
        max_exponent=np.inf, sample_time=1e-4)


def _replay(ref, est):
    tr = est.trace(ref["penetration"], ref["v_slave_pd"], ref["f_slave_rfob"])
    # the listing's gate: contact = deltaX > 0 && eFs_ext > 0
    np.testing.assert_array_equal(tr.updated, ref["contact"] != 0)
    assert tr.updated.sum() > 2000
    return tr


@pytest.mark.parametrize("stage2", STAGES)
@pytest.mark.parametrize("stage1", STAGES)
def test_library_double_stage_is_the_listing_bit_for_bit(stage1, stage2, reference_source,
                                                        tmp_path):
    defines = dict(RUN, KL_EST=STAGES.index(stage1), N_EST=STAGES.index(stage2))
    ref = run_reference(compile_reference(defines, tmp_path, reference_source), tmp_path)
    tr = _replay(ref, listing_estimator(stage1, stage2))
    for got, name in ((tr.stiffness, "k_hat"), (tr.damping, "lambda_hat"),
                      (tr.exponent, "n_hat"), (tr.beta, "beta")):
        np.testing.assert_array_equal(got, ref[name], err_msg=name)
    if stage2 != "fixed":
        assert np.ptp(ref["n_hat"][ref["contact"] != 0]) > 0  # stage 2 did move n


def test_library_double_stage_constant_forgetting_is_the_listing(reference_source, tmp_path):
    defines = dict(RUN, UPDATE=0, BETA=0.995)
    ref = run_reference(compile_reference(defines, tmp_path, reference_source), tmp_path)
    tr = _replay(ref, listing_estimator("standard", "standard", forgetting="constant",
                                        beta=0.995))
    for got, name in ((tr.stiffness, "k_hat"), (tr.damping, "lambda_hat"),
                      (tr.exponent, "n_hat")):
        np.testing.assert_array_equal(got, ref[name], err_msg=name)
    assert np.all(ref["beta"] == 0.995)
