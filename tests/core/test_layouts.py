"""Slot layouts and shared codes: generated from their names tuples, no overlaps, no gaps."""
import ast
import inspect
import re

import pytest

from palpate.core import codes, slots

# (module, names tuple, constant prefix, size constant) of every generated layout
LAYOUTS = [
    ("palpate.core.simulation.layout", "PARAM_NAMES", "P_", "N_PARAMS"),
    ("palpate.core.simulation.layout", "STATE_NAMES", "S_", "N_STATE"),
    ("palpate.core.simulation.layout", "LOG_NAMES", "L_", "N_LOG"),
    ("palpate.core.simulation.layout", "TRACE_NAMES", "TR_", "N_TRACE"),
    ("palpate.core.estimation.recursive.layout", "STATE_NAMES", "S_", "STATE_SIZE"),
    ("palpate.core.estimation.recursive.layout", "PARAM_NAMES", "M_", "PARAM_SIZE"),
    ("palpate.core.estimation.recursive.layout", "TRACE_NAMES", "T_", "TRACE_COLS"),
    ("palpate.core.detection.layout", "CONTACT_OUT_NAMES", "C_", "C_NCOLS"),
    ("palpate.core.detection.layout", "THRESHOLD_PARAM_NAMES", "TH_", "TH_NPARAMS"),
    ("palpate.core.detection.layout", "THRESHOLD_STATE_NAMES", "TS_", "TH_NSTATE"),
    ("palpate.core.detection.layout", "DITHER_PARAM_NAMES", "DP_", "DP_NPARAMS"),
    ("palpate.core.detection.layout", "DITHER_STATE_NAMES", "DT_", "DP_NSTATE"),
    ("palpate.core.detection.layout", "RING_NAMES", "RING_", "RING_NCOLS"),
    ("palpate.core.detection.layout", "DEFORMATION_PARAM_NAMES", "DF_", "DF_NPARAMS"),
    ("palpate.core.detection.layout", "DEFORMATION_STATE_NAMES", "DFS_", "DF_NSTATE"),
    ("palpate.core.detection.layout", "DEFORMATION_OUT_NAMES", "DO_", "DO_NCOLS"),
    ("palpate.core.detection.goertzel", "STREAM_STATE_NAMES", "GS_", "GS_SIZE"),
    ("palpate.core.detection.goertzel", "SLIDING_STATE_NAMES", "SG_", "SG_HEADER"),
    ("palpate.core.detection.goertzel", "DECIMATE_STATE_NAMES", "DM_", "DM_SIZE"),
    ("palpate.core.models.elastoplastic", "PARAM_NAMES", "EP_", "EP_NPARAMS"),
    ("palpate.core.models.elastoplastic", "STATE_NAMES", "EP_S_", "EP_NSTATE"),
    ("palpate.core.database.reproduction", "ENV_NAMES", "VE_", "N_VIRTUAL_ENV"),
    ("palpate.core.database.reproduction", "VIRTUAL_LOG_NAMES", "VL_", "N_VIRTUAL_LOG"),
    ("palpate.core.database.reproduction", "STATE_NAMES", "VS_", "N_VIRTUAL_STATE"),
    ("palpate.core.database.matching", "MATCH_NAMES", "MT_", "N_MATCH"),
    ("palpate.core.database.matching", "OUT_NAMES", "MO_", "N_MATCH_OUT"),
]


def test_generated_blocks_are_current():
    assert slots.stale_modules() == []
    found = {mod for _, mod in slots.generated_modules()}
    assert {mod for mod, *_ in LAYOUTS} <= found


@pytest.mark.parametrize("module,names,prefix,size", LAYOUTS,
                         ids=[f"{m.rsplit('.', 1)[1]}.{n}" for m, n, _, _ in LAYOUTS])
def test_slots_tile_the_array_without_overlap(module, names, prefix, size):
    import importlib
    mod = importlib.import_module(module)
    entries = slots.offsets(getattr(mod, names))
    consts = slots.constants(getattr(mod, names), prefix)  # raises if two names collide
    assert len(consts) == len(entries)
    taken = []
    for (const, offset), (name, start, width) in zip(consts.items(), entries):
        assert getattr(mod, const) == offset == start, name
        taken += range(offset, offset + width)
    assert sorted(taken) == list(range(getattr(mod, size)))  # no overlap, no gap
    assert len({n for n, _, _ in entries}) == len(entries)


def test_no_constant_without_a_name():
    """Every ``PREFIX_*`` integer of a layout module comes from one of its names tuples."""
    import importlib
    by_module = {}
    for module, names, prefix, size in LAYOUTS:
        by_module.setdefault(module, []).append((names, prefix, size))
    for module, tables in by_module.items():
        mod = importlib.import_module(module)
        declared = {size for _, _, size in tables}
        for names, prefix, _ in tables:
            declared |= set(slots.constants(getattr(mod, names), prefix))
        prefixes = tuple(p for _, p, _ in tables)
        stray = [k for k, v in vars(mod).items() if k.startswith(prefixes) and type(v) is int
                 and k not in declared]
        assert stray == [], module


CODE_TABLES = {
    "ENVIRONMENT_MODELS": ("MODEL_KELVIN_VOIGT", "MODEL_HUNT_CROSSLEY", "MODEL_ELASTO_PLASTIC"),
    "STAGES": ("STAGE_BASIC", "STAGE_STANDARD", "STAGE_FIXED"),
    "FORGETTING_LAWS": ("FF_CONSTANT", "FF_EXPONENTIAL", "FF_ERROR"),
    "OPERATOR_PROFILES": ("PROFILE_APPENDIX_A", "PROFILE_CONSTANT", "PROFILE_SINE",
                          "PROFILE_RAMP", "PROFILE_FROM_FILE"),
    "COUNTERMEASURES": ("CM_NONE", "CM_HOLD", "CM_LIMIT", "CM_RETRACT"),
    "PENETRATION_REFERENCES": ("REF_TRUE_POSITION", "REF_DETECTED"),
    "IDENTIFICATION_MODES": ("ID_LAST_SAMPLE", "ID_AVERAGE"),
    "OBSERVER_DISCRETIZATIONS": ("OBS_OFF", "OBS_EULER_DELAYED", "OBS_EULER", "OBS_EXACT"),
    "ANTI_WINDUP": ("AW_NONE", "AW_TRACE", "AW_DIRECTIONAL"),
    "REGRESSIONS": ("REG_KV", "REG_LOG", "REG_HCN"),
    "KERNELS": ("KERNEL_EXACT", "KERNEL_FAST"),
    "ESTIMATOR_KERNELS": ("KV", "DS", "LOG", "KALMAN", "NLMS", "SW", "GN"),
}


@pytest.mark.parametrize("table", sorted(CODE_TABLES))
def test_codes_are_the_index_in_their_table(table):
    names = getattr(codes, table)
    consts = CODE_TABLES[table]
    assert len(names) == len(consts) == len(set(names))
    assert [getattr(codes, c) for c in consts] == list(range(len(names)))
    assert [codes.code(names, n) for n in names] == list(range(len(names)))
    with pytest.raises(ValueError, match="is not one of"):
        codes.code(names, "no-such-name")


def test_registries_use_the_shared_codes():
    from palpate.detection.detectors import CONTACT_DETECTORS
    from palpate.estimation.recursive import ESTIMATORS
    from palpate.models import MODELS
    from palpate.scenario.options import estimator_methods
    from palpate.scenario.schema import SCHEMA

    assert tuple(MODELS) == codes.ENVIRONMENT_MODELS
    assert all(codes.ENVIRONMENT_MODELS[cls.code] == name for name, cls in MODELS.items())
    assert SCHEMA["environment"]["model"].allowed() == codes.ENVIRONMENT_MODELS
    assert SCHEMA["contact"]["method"].allowed() == tuple(CONTACT_DETECTORS)
    methods = SCHEMA["estimator"]["method"].allowed()
    assert methods == estimator_methods() and methods[0] == "double-stage"
    assert set(methods[1:]) == {"double-stage-rls"} | set(ESTIMATORS) - {"double-stage"}
    from palpate.core.estimation import recursive as rls
    assert [getattr(rls, c) for c in ("KV", "DS", "LOG", "KALMAN", "NLMS", "SW", "GN")] == \
        list(range(len(rls.METHOD_NAMES)))
    for cls in ESTIMATORS.values():
        assert rls.METHOD_NAMES[cls._code] == cls.method


def _template_source():
    from palpate.core.simulation.closed_loop import template
    return inspect.getsource(template.run_block_template)


def test_every_simulator_state_variable_is_loaded_stored_and_used():
    from palpate.core.simulation import layout as L
    src = _template_source()
    tree = ast.parse(src)
    loads, stores = {}, {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            tgt, val = node.targets[0], node.value
            text = ast.unparse(val)
            m = re.search(r"s\[L\.S_(\w+)\]", text)
            if isinstance(tgt, ast.Name) and m:
                loads[m.group(1)] = tgt.id
            if isinstance(tgt, ast.Subscript) and ast.unparse(tgt).startswith("s[L.S_"):
                stores[ast.unparse(tgt)[6:-1]] = text
    for entry, (name, _, _) in zip(L.STATE_NAMES, slots.offsets(L.STATE_NAMES)):
        const = slots.constant(entry)
        assert loads.get(const) == name, f"{name} is not loaded into a variable of its name"
        assert name in stores[const], f"{name} is not stored back"
    # and each is used in the loop between the load and the store
    body = src[src.index("for k in range(n):"):src.index("# --- store state")]
    unused = [n for n, _, _ in slots.offsets(L.STATE_NAMES) if not re.search(rf"\b{n}\b", body)]
    assert unused == []


def test_constants_of_colliding_names_are_refused():
    with pytest.raises(ValueError, match="S_DDXM_RES"):
        slots.constants(("ddxm_res", "Ddxm_res"), "S_")
    assert slots.constants(("ddxm_res", "Ddxm_res=PD_VM_RES", "p:9", "q=Q0:3"), "S_") == \
        {"S_DDXM_RES": 0, "S_PD_VM_RES": 1, "S_P": 2, "S_Q0": 11}


def test_a_run_cut_into_blocks_is_the_run_in_one_block():
    """The state carries everything across blocks: 7 uneven blocks give the one-block run bit
    for bit (a slot shared by two variables, as ddxm_res and Ddxm_res once were, breaks it)."""
    import numpy as np

    from palpate.core.simulation import layout as L
    from palpate.core.models.elastoplastic import EP_NPARAMS, EP_NSTATE
    from palpate.core.simulation.closed_loop import run_block
    from palpate.scenario.schema import load_scenario
    from palpate.simulation.closed_loop import initial_state, kernel_parameters

    sc = load_scenario("appendix-a", {"simulation.steps": 6000, "simulation.log_every": 1,
                                      "environment.position": 0.005})  # contact at 0.47 s
    logs = []
    for cuts in ([0, 6000], [0, 1, 2, 700, 701, 2500, 4999, 6000]):
        p, s = kernel_parameters(sc), initial_state(sc)
        log = np.empty((6000, L.N_LOG))
        row = 0
        for i0, i1 in zip(cuts[:-1], cuts[1:]):
            row = run_block(p, s, i0, i1 - i0, log, row, np.empty((0, 3)), np.zeros(1),
                            np.zeros(1), np.empty((0, L.N_TRACE)), np.zeros(EP_NPARAMS),
                            np.zeros(EP_NSTATE))
        logs.append(log[:row])
    np.testing.assert_array_equal(logs[0], logs[1])
