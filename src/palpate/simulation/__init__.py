"""Simulation of the closed loop of chapter 2: ``simulate(scenario) -> Run``.

* :mod:`.closed_loop` -- the driver, :func:`simulate`: memory check, preparation, blocks, the
  run's signals (kernel: :mod:`palpate.core.simulation`);
* :mod:`.parameters` -- the kernel's inputs packed from a scenario (parameters, initial state,
  operator table, environment arrays);
* :mod:`.summary` -- the run's JSON summary, fed block by block;
* :mod:`.online` -- what runs beside the loop, block by block (library estimators, detectors);
* :mod:`.compilation` -- the compile notice and compile-ahead;
* :mod:`.deployment` -- :func:`precompile`, what ``palpate compile`` runs;
* :mod:`.reference` -- the thesis' Appendix A C program, compiled and run as a reference.
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["simulate", "Run", "kernel_parameters", "initial_state", "memory_budget",
           "log_bytes", "OnlinePipeline", "compile_notice", "precompile",
           "find_reference_source", "compile_reference", "run_reference"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(["simulate", "Run", "memory_budget", "log_bytes"], "closed_loop"),
    **dict.fromkeys(["kernel_parameters", "initial_state"], "parameters"),
    "OnlinePipeline": "online",
    "compile_notice": "compilation", "precompile": "deployment",
    **dict.fromkeys(["find_reference_source", "compile_reference", "run_reference"],
                    "reference"),
}, rest="closed_loop")
