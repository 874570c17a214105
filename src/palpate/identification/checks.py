"""Self-checks on an identification's result (issue 24): each finding becomes a warning in the
summary's ``warnings`` (and on stderr from the command line) and marks the parameters it
affects in ``summary["suspect"]``.

* the online estimate differs from the offline least-squares fit of the same samples by more
  than 10 %, or by more than 3 combined standard deviations and 1 % (below 1 % a difference
  is not worth a warning, however small the standard deviations of a clean recording);
* the fit's NRMSE (the online parameters' force residual over the force's range) is over 0.2;
* a negative stiffness or damping (a passive environment has neither).
"""
from __future__ import annotations

import math

__all__ = ["self_checks", "RELATIVE_LIMIT", "SIGMA_LIMIT", "NRMSE_LIMIT"]

#: Relative online-vs-offline difference above which a parameter is suspect.
RELATIVE_LIMIT = 0.10
#: Difference in combined standard deviations above which (and above 1 %) it is suspect.
SIGMA_LIMIT = 3.0
#: Normalised RMS residual of the fit above which the model does not describe the data.
NRMSE_LIMIT = 0.2

_NAMES = ("stiffness", "damping", "exponent")


def self_checks(summary: dict) -> tuple[list[str], dict]:
    """The warnings and the suspect parameters of an identification summary.

    Parameters
    ----------
    summary : dict
        :attr:`palpate.identification.Identification.summary` (``parameters``, ``std``,
        ``fit``, ``offline``, ``identifiable``).

    Returns
    -------
    warnings : list of str
        One line per finding.
    suspect : dict
        Parameter name -> list of the short reasons (``"offline"``, ``"nrmse"``,
        ``"negative"``).
    """
    warnings, suspect = [], {}
    params = summary.get("parameters") or {}
    std = summary.get("std") or {}
    ident = summary.get("identifiable") or {}

    def mark(name, reason):
        suspect.setdefault(name, [])
        if reason not in suspect[name]:
            suspect[name].append(reason)

    for name in ("stiffness", "damping"):
        p = params.get(name)
        if p is not None and ident.get(name, True) and p < 0:
            warnings.append(f"the {name} is negative ({p:.6g}): a passive environment has none; "
                            "the model or the contact does not fit the recording")
            mark(name, "negative")
    off = summary.get("offline") or {}
    opar, ostd = off.get("parameters") or {}, off.get("std") or {}
    for name in _NAMES:
        a, b = params.get(name), opar.get(name)
        if a is None or b is None or not ident.get(name, True) or b == 0.0:
            continue
        diff = abs(a - b)
        rel = diff / abs(b)
        sig = math.hypot(std.get(name) or 0.0, ostd.get(name) or 0.0)
        if rel > RELATIVE_LIMIT or (rel > 0.01 and sig > 0.0 and diff > SIGMA_LIMIT * sig):
            why = (f"{rel:.1%}" if rel > RELATIVE_LIMIT
                   else f"{diff / sig:.1f} standard deviations ({rel:.1%})")
            warnings.append(f"the online {name} {a:.6g} differs from the offline fit {b:.6g} "
                            f"by {why}: the online estimate has not settled, or the data "
                            "cannot support it")
            mark(name, "offline")
    nrmse = (summary.get("fit") or {}).get("nrmse")
    if nrmse is not None and nrmse > NRMSE_LIMIT:
        warnings.append(f"the fit's NRMSE is {nrmse:.3g} (over {NRMSE_LIMIT}): the model does "
                        "not describe the recording's force")
        for name in _NAMES:
            if params.get(name) is not None:
                mark(name, "nrmse")
    return warnings, suspect
