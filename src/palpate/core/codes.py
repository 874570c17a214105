"""Integer codes shared by the kernels, the simulation driver, the scenario and the reference.

Each extension point has a tuple of names whose index is the code the kernels see.  The
constants are written out (numba folds them into the compiled code; linters and IDEs resolve
them) and ``tests/core/test_layouts.py`` checks them against the name tuples.  Adding a value to an
extension point is one line here: its name at the end of the tuple and its constant below.
"""

#: ``environment.model`` (the listing's ENVIRONMENT: 0 Kelvin-Voigt, 1 Hunt-Crossley).
ENVIRONMENT_MODELS = ("kelvin-voigt", "hunt-crossley", "elasto-plastic")
MODEL_KELVIN_VOIGT = 0
MODEL_HUNT_CROSSLEY = 1
MODEL_ELASTO_PLASTIC = 2

#: ``estimator.stage1`` / ``estimator.stage2`` (the listing's KL_EST / N_EST).
STAGES = ("appendix-basic", "standard", "fixed")
STAGE_BASIC = 0
STAGE_STANDARD = 1
STAGE_FIXED = 2

#: ``estimator.forgetting``: constant beta, exponential (4.22) or error-dependent (4.23).
FORGETTING_LAWS = ("constant", "exponential", "error-dependent")
FF_CONSTANT = 0
FF_EXPONENTIAL = 1
FF_ERROR = 2

#: ``operator.profile``.
OPERATOR_PROFILES = ("appendix-a", "constant", "sine", "ramp", "from-file")
PROFILE_APPENDIX_A = 0
PROFILE_CONSTANT = 1
PROFILE_SINE = 2
PROFILE_RAMP = 3
PROFILE_FROM_FILE = 4

#: ``deformation.countermeasure``: what the loop does once a deformation is detected.
COUNTERMEASURES = ("none", "hold", "limit", "retract")
CM_NONE = 0
CM_HOLD = 1
CM_LIMIT = 2
CM_RETRACT = 3

#: ``estimator.penetration_reference``.
PENETRATION_REFERENCES = ("true-position", "detected")
REF_TRUE_POSITION = 0
REF_DETECTED = 1

#: ``estimator.force_signal``: the force the estimator sees.
FORCE_SIGNALS = ("rfob", "measured", "true")
FS_RFOB = 0
FS_MEASURED = 1
FS_TRUE = 2

#: ``controller.disturbance_identification``.
IDENTIFICATION_MODES = ("last-sample", "average")
ID_LAST_SAMPLE = 0
ID_AVERAGE = 1

#: Observer-matched regressor filter of the library estimators (``observer_discretization``).
OBSERVER_DISCRETIZATIONS = ("off", "euler-delayed", "euler", "exact")
OBS_OFF = 0
OBS_EULER_DELAYED = 1
OBS_EULER = 2
OBS_EXACT = 3

#: Covariance anti-windup of the library estimators (``anti_windup``).
ANTI_WINDUP = ("none", "trace", "directional")
AW_NONE = 0
AW_TRACE = 1
AW_DIRECTIONAL = 2

#: Regression of the generic linear methods (``model`` option of kalman, nlms, sliding-window).
REGRESSIONS = ("kelvin-voigt", "log", "hunt-crossley")
REG_KV = 0
REG_LOG = 1
REG_HCN = 2

#: ``simulation.kernel``: the listing's arithmetic (bit-exact) or the fast arithmetic.
KERNELS = ("exact", "fast")
KERNEL_EXACT = 0
KERNEL_FAST = 1

#: Kernel families of the library estimators (``prm[M_METHOD]`` of
#: :mod:`palpate.core.estimation.recursive`), one per estimator of
#: :mod:`palpate.estimation.recursive`.
ESTIMATOR_KERNELS = ("kelvin-voigt", "double-stage", "log", "kalman", "nlms", "sliding-window",
                     "gauss-newton")
KV = 0
DS = 1
LOG = 2
KALMAN = 3
NLMS = 4
SW = 5
GN = 6

def code(table: tuple, name: str) -> int:
    """The code of ``name`` in one of the tables above (ValueError naming the allowed names)."""
    try:
        return table.index(name)
    except ValueError:
        raise ValueError(f"{name!r} is not one of {', '.join(table)}") from None
