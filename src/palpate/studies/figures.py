"""Figures of a sweep: a metric over two varied keys, box plots over seeds, error vs bound.

``[[figure]]`` tables of a spec choose them::

    [[figure]]
    kind = "heatmap"          # "heatmap", "scatter", "box" or "bound"
    metric = "k_err"
    x = "environment.stiffness"
    y = "estimator.initial_stiffness"   # heatmap; scatter: optional colour key
    by = "estimator.method"   # box / bound: one series per value
    bound = "crlb_k"          # bound: the metric drawn as the lower bound
    label = "relative error of K [-]"

Without ``[[figure]]``, :func:`write_figures` draws a heat map (two varied keys) or a scatter
(one) of every numeric metric, and box plots over ``simulation.seed`` when seeds vary. Every
function takes ``ax=None`` and returns the Figure.
"""
from __future__ import annotations

import re
from pathlib import Path

from ..errors import SweepSpecError

__all__ = ["check_figures", "write_figures", "heatmap", "scatter", "box", "bound",
           "axis_label"]

_KINDS = {"heatmap": ("metric", "x", "y"), "scatter": ("metric", "x"), "box": ("metric",),
          "bound": ("metric", "x", "bound")}
_OPTIONAL = {"y", "by", "label", "name", "kind", "bound", "x", "metric", "log"}


def check_figures(origin, figures, varied, metrics):
    """Validate ``[[figure]]`` tables against the varied keys and metrics."""
    for i, f in enumerate(figures):
        where = f"{origin}: [[figure]] {i}"
        kind = f.get("kind")
        if kind not in _KINDS:
            raise SweepSpecError(f"{where}: 'kind' must be one of {', '.join(_KINDS)}, "
                                 f"got {kind!r}")
        for k in f:
            if k not in _OPTIONAL:
                raise SweepSpecError(f"{where}: unknown key '{k}' (allowed: "
                                     f"{', '.join(sorted(_OPTIONAL))})")
        for k in _KINDS[kind]:
            if k not in f:
                raise SweepSpecError(f"{where}: a '{kind}' figure needs '{k}'")
        for k in ("metric", "bound"):
            if k in f and f[k] not in metrics:
                raise SweepSpecError(f"{where}: '{k}' names no metric: {f[k]!r} "
                                     f"(metrics: {', '.join(metrics)})")
        for k in ("x", "y", "by"):
            names = f.get(k, [])
            for n in ([names] if isinstance(names, str) else names):
                if n not in varied:
                    raise SweepSpecError(f"{where}: '{k}' names no varied key: {n!r}")


def axis_label(key: str, label: str | None = None) -> str:
    """A varied key with its unit from the scenario schema: 'environment.stiffness [N/m]'."""
    if label:
        return label
    from ..scenario.schema import SCHEMA
    s, _, k = key.partition(".")
    doc = SCHEMA.get(s, {}).get(k)
    unit = None
    if doc is not None and doc.kind in ("float", "int", "float-or-none"):
        m = re.findall(r"\[([^\]]+)\]", doc.doc)
        unit = m[-1] if m else "-"
    elif key == "simulation.seed" or key == "base":
        unit = None
    return f"{key} [{unit}]" if unit else key


def _metric_label(spec, name, label=None):
    if label:
        return label
    from .metrics import Metric
    m: Metric = spec.metrics[name] if spec is not None else None
    unit = "-"
    if m is not None:
        path = m.args[0] if m.kind in ("path", "crlb") else ""
        last = str(path).split(".")[-1]
        if m.kind in ("relative_error", "abs_relative_error", "ratio", "count"):
            unit = "-"
        elif m.kind == "first_crossing" or "time" in last:
            unit = "s"
        elif last in ("position", "position_error", "permanent_set", "max_penetration"):
            unit = "m"
        elif last in ("rms", "max_abs", "final_force_error", "master", "slave"):
            unit = "N"
        elif last == "stiffness":
            unit = "N/m^n"
        elif last == "damping":
            unit = "N s/m^(n+1)"
    return f"{name} [{unit}]"


def _ax(ax):
    import matplotlib
    if ax is None:
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4.5))
        return fig, ax
    return ax.figure, ax


def heatmap(df, metric, x, y, spec=None, ax=None, label=None):
    """Mean of ``metric`` over the runs of each (x, y) cell, as a heat map."""
    fig, ax = _ax(ax)
    ok = df[df["status"] == "ok"]
    table = ok.pivot_table(index=y, columns=x, values=metric, aggfunc="mean")
    im = ax.imshow(table.to_numpy(dtype=float), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(table.columns)), [f"{v:.3g}" if isinstance(v, float) else str(v)
                                               for v in table.columns], rotation=45)
    ax.set_yticks(range(len(table.index)), [f"{v:.3g}" if isinstance(v, float) else str(v)
                                             for v in table.index])
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    fig.colorbar(im, ax=ax, label=_metric_label(spec, metric, label))
    ax.set_title(f"{metric} (mean over the other keys)")
    fig.tight_layout()
    return fig


def scatter(df, metric, x, y=None, spec=None, ax=None, label=None, log=False):
    """``metric`` against the varied key ``x`` (coloured by ``y`` if given)."""
    fig, ax = _ax(ax)
    ok = df[df["status"] == "ok"]
    if y is None:
        ax.plot(ok[x], ok[metric], "o", ms=4)
    else:
        for val, g in ok.groupby(y, sort=True):
            ax.plot(g[x], g[metric], "o", ms=4, label=f"{y} = {val}")
        ax.legend(fontsize=7)
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(_metric_label(spec, metric, label))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def box(df, metric, x=None, by=None, spec=None, ax=None, label=None):
    """Box plots of ``metric`` over the seeds (and every other unlisted key), per x and by."""
    fig, ax = _ax(ax)
    ok = df[df["status"] == "ok"]
    keys = _keys(by) + _keys(x)
    if keys:
        groups = list(ok.groupby(keys, sort=True))
        data = [g[metric].dropna().to_numpy(dtype=float) for _, g in groups]
        labels = [", ".join(str(v) for v in (k if isinstance(k, tuple) else (k,)))
                  for k, _ in groups]
    else:
        data, labels = [ok[metric].dropna().to_numpy(dtype=float)], ["all runs"]
    ax.boxplot(data, tick_labels=labels)
    ax.tick_params(axis="x", rotation=30, labelsize=7)
    ax.set_xlabel(" / ".join(axis_label(k) for k in keys) if keys else "")
    ax.set_ylabel(_metric_label(spec, metric, label))
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def bound(df, metric, x, bound, by=None, spec=None, ax=None, label=None, log=True):
    """Spread over the runs of ``metric`` (std) per x and by, beside a lower bound's mean."""
    fig, ax = _ax(ax)
    ok = df[df["status"] == "ok"]
    series = list(ok.groupby(_keys(by), sort=True)) if by else [("all", ok)]
    for val, g in series:
        s = g.groupby(x, sort=True)[metric].std(ddof=1)
        val = ", ".join(map(str, val)) if isinstance(val, tuple) else val
        ax.plot(s.index, s.to_numpy(), "o-", label=f"std of {metric}, {val}")
    b = ok.groupby(x, sort=True)[bound].mean()
    ax.plot(b.index, b.to_numpy(), "k--", lw=2, label=f"Cramér–Rao bound ({bound})")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(_metric_label(spec, metric, label))
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def _keys(k):
    return [] if k is None else ([k] if isinstance(k, str) else list(k))


def _numeric(df, name):
    return name in df and df[name].dtype.kind in "fi"


def write_figures(df, spec, directory) -> list[Path]:
    """Draw the spec's ``[[figure]]`` tables (or the automatic ones) as PNG into directory."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = list(spec.figures)
    if not figs:
        keys = [k for k in spec.varied if k not in spec.seed_keys]
        for m in spec.metrics:
            if not _numeric(df, m):
                continue
            if len(keys) >= 2:
                figs.append({"kind": "heatmap", "metric": m, "x": keys[0], "y": keys[1]})
            elif keys:
                figs.append({"kind": "scatter", "metric": m, "x": keys[0]})
            if spec.seed_keys:
                figs.append({"kind": "box", "metric": m, **({"x": keys[0]} if keys else {})})
    written = []
    for i, f in enumerate(figs):
        kind = f["kind"]
        if not _numeric(df, f["metric"]):
            continue
        if kind == "heatmap":
            fig = heatmap(df, f["metric"], f["x"], f["y"], spec, label=f.get("label"))
        elif kind == "scatter":
            fig = scatter(df, f["metric"], f["x"], f.get("y"), spec, label=f.get("label"),
                          log=f.get("log", False))
        elif kind == "box":
            fig = box(df, f["metric"], f.get("x"), f.get("by"), spec, label=f.get("label"))
        else:
            fig = bound(df, f["metric"], f["x"], f["bound"], f.get("by"), spec,
                        label=f.get("label"), log=f.get("log", True))
        name = f.get("name") or f"{i:02d}-{kind}-{f['metric']}"
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
