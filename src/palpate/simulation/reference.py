"""The thesis' Appendix A C program as an independent reference.

Compiles ``thesis_appendix_a.c`` (found in ``$PALPATE_SHARED/reference`` or
``../shared/reference``) with gcc and ``-DNAME=value`` overrides, runs it, and reads its TSV.
:data:`DEFINE_TO_KEY` maps each ``#define`` onto its scenario key (docs/contracts.md), so a
configuration can be run by both programs and compared signal by signal.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..core import codes

__all__ = ["find_reference_source", "compile_reference", "run_reference", "scenario_overrides",
           "DEFINE_TO_KEY", "TSV_TO_SIGNAL"]


#: ``#define`` of the listing -> (scenario key, converter).
DEFINE_TO_KEY = {
    "T": ("simulation.sample_time", float),
    "STEP": ("simulation.steps", int),
    "COUNT": ("simulation.log_every", int),
    "Mn": ("plant.mass", float),
    "Kt": ("plant.force_constant", float),
    "FMDIS": ("plant.master_disturbance", float),
    "FSDIS": ("plant.slave_disturbance", float),
    "Kf": ("controller.force_gain", float),
    "Kp": ("controller.position_gain", float),
    "Kv": ("controller.velocity_gain", float),
    "Ka": ("controller.acceleration_gain", float),
    "Gobs": ("controller.dob_cutoff", float),
    "Greac": ("controller.rfob_cutoff", float),
    "PD": ("controller.pseudo_derivative", lambda v: bool(int(v))),
    "Gpd": ("controller.derivative_cutoff", float),
    "F_CMD": ("operator.force", float),
    "FSIN": ("operator.frequency", float),
    "fd": ("operator.dither_frequency", float),
    "ENVIRONMENT": ("environment.model", lambda v: codes.ENVIRONMENT_MODELS[int(v)]),
    "X_ENV": ("environment.position", float),
    "BETA": ("estimator.forgetting_factor", float),
    "UPDATE": ("estimator.forgetting", lambda v: "error-dependent" if int(v) else "constant"),
    "alpha1": ("estimator.alpha1", float),
    "alpha2": ("estimator.alpha2", float),
    "alpha3": ("estimator.alpha3", float),
    "KINIT": ("estimator.initial_stiffness", float),
    "LINIT": ("estimator.initial_damping", float),
    "NINIT": ("estimator.initial_exponent", float),
    "GAMMA": ("estimator.initial_covariance", float),
    "KL_EST": ("estimator.stage1", lambda v: codes.STAGES[int(v)]),
    "N_EST": ("estimator.stage2", lambda v: codes.STAGES[int(v)]),
}
#: The environment constants depend on the model: (KV name, HC name) -> key.
_ENV_DEFINES = {"stiffness": ("Ke", "K"), "damping": ("De", "Lambda"), "exponent": (None, "NEXP")}
_LISTING_ENV = {"Ke": 1000.0, "De": 100.0, "K": 100000.0, "Lambda": 10000.0, "NEXP": 1.2}

#: Column of the reference TSV -> (signal name, sign).
TSV_TO_SIGNAL = {
    "time": ("time", 1), "Fm": ("f_operator", 1), "Fm_res": ("f_master_rfob", 1),
    "Fs": ("f_contact", -1), "Fs_res": ("f_slave_rfob", 1), "eFm_dob": ("f_master_dob", 1),
    "eFm_dis": ("f_master_disturbance", 1), "eFs_dob": ("f_slave_dob", 1),
    "eFs_dis": ("f_slave_disturbance", 1), "xm_res": ("x_master", 1),
    "xs_res": ("x_slave", 1), "dxm_res": ("v_master", 1), "dxs_res": ("v_slave", 1),
    "Ddxm_res": ("v_master_pd", 1), "Ddxs_res": ("v_slave_pd", 1),
    "deltaX": ("penetration", 1), "ex_env": ("x_contact", 1), "contact": ("contact", 1),
    "eFs_ext2": ("f_slave_rfob_fast", 1), "eF": ("f_hat", 1), "eF_err": ("f_error", 1),
    "ek": ("k_hat", 1), "elambda": ("lambda_hat", 1), "en": ("n_hat", 1), "beta": ("beta", 1),
}


def find_reference_source() -> Path | None:
    """Path of ``thesis_appendix_a.c``, or None when ``../shared`` is absent."""
    candidates = []
    if os.environ.get("PALPATE_SHARED"):
        candidates.append(Path(os.environ["PALPATE_SHARED"]) / "reference")
    if os.environ.get("PALPATE_DATA"):
        candidates.append(Path(os.environ["PALPATE_DATA"]).parent / "reference")
    here = Path(__file__).resolve()
    candidates += [p / "shared" / "reference" for p in (here.parents[4], Path.cwd().parent)]
    for c in candidates:
        f = c / "thesis_appendix_a.c"
        if f.is_file():
            return f
    return None


def compile_reference(defines: dict, workdir: Path, source: Path | None = None,
                      write: bool = True) -> Path:
    """Compile the listing with ``gcc -O2 -DNAME=value ... -lm`` into ``workdir``.

    Parameters
    ----------
    defines : dict
        ``NAME -> value`` passed as ``-DNAME=value``.
    workdir : Path
        Folder of the executable.
    source : Path, optional
        The listing; default :func:`find_reference_source`.
    write : bool
        ``False`` compiles with ``-DWRITE=0`` (no output file).
    """
    source = source or find_reference_source()
    if source is None:
        raise FileNotFoundError("thesis_appendix_a.c not found (set PALPATE_SHARED)")
    gcc = shutil.which("gcc")
    if gcc is None:
        raise FileNotFoundError("gcc not found")
    flags = [f"-D{k}={v}" for k, v in defines.items()]
    if not write:
        flags.append("-DWRITE=0")
    tag = abs(hash((tuple(sorted(defines.items())), write))) % 10**12
    exe = Path(workdir) / f"appendix_a_{tag}"
    subprocess.run([gcc, "-O2", *flags, str(source), "-o", str(exe), "-lm"], check=True,
                   capture_output=True)
    return exe


def run_reference(exe: Path, workdir: Path) -> dict[str, np.ndarray]:
    """Run a compiled reference and return its TSV as palpate signal names and signs.

    Parameters
    ----------
    exe : Path
        The executable of :func:`compile_reference`.
    workdir : Path
        Its folder, where it writes its TSV.
    """
    out = Path(workdir) / (exe.name + ".tsv")
    subprocess.run([str(exe), str(out)], check=True, capture_output=True)
    data = np.genfromtxt(out, delimiter="\t", names=True)
    return {TSV_TO_SIGNAL[n][0]: TSV_TO_SIGNAL[n][1] * np.asarray(data[n], dtype=float)
            for n in data.dtype.names}


def scenario_overrides(defines: dict) -> dict:
    """Scenario overrides ``{"section.key": value}`` equivalent to the listing's defines."""
    out = {}
    for name, value in defines.items():
        if name in DEFINE_TO_KEY:
            key, conv = DEFINE_TO_KEY[name]
            out[key] = conv(value)
    hc = int(defines.get("ENVIRONMENT", 1)) == 1
    for key, (kv_name, hc_name) in _ENV_DEFINES.items():
        name = hc_name if hc else kv_name
        if name is not None:
            out[f"environment.{key}"] = float(defines.get(name, _LISTING_ENV[name]))
    return out
