"""The HTML page of the thesis items (``thesis.html``): one section per item, self-contained."""
from __future__ import annotations

from pathlib import Path

__all__ = ["write_html"]


def write_html(items, path) -> Path:
    """``thesis.html``: one section per item (thesis against palpate, match, explanation,
    figures embedded as PNG), self-contained.

    Parameters
    ----------
    items : list of Item
        The items (from :func:`~palpate.thesis.run_items`), with their figures.
    path : str or Path
        The HTML file, written atomically.

    Returns
    -------
    Path
        The file written.
    """
    import html as _h
    import json
    from ..recordings.io import atomic_path, json_default
    from ..plots.report import figure_png, img_tag, render_html
    n_match = sum(1 for it in items if it.match)
    rows = "".join(
        f"<tr><td>{_h.escape(it.id)}</td><td>{_h.escape(it.title)}</td>"
        f"<td class=\"{'match' if it.match else 'nomatch'}\">"
        f"{'match' if it.match else 'differs'}</td></tr>" for it in items)
    sections = [("Overview", f"<p>{n_match} of {len(items)} items match.</p>"
                 f"<table><tr><th>id</th><th>content</th><th>result</th></tr>{rows}</table>")]
    for it in items:
        figs = "".join(f"<figure>{img_tag(figure_png(fig), name)}<figcaption>"
                       f"{_h.escape(it.id)} {_h.escape(name)}</figcaption></figure>"
                       for name, fig in it.figures)
        body = (f"<p>preset <code>{_h.escape(it.preset)}</code>; criterion: "
                f"{_h.escape(it.criterion)}; "
                f"<span class=\"{'match' if it.match else 'nomatch'}\">"
                f"{'match' if it.match else 'differs'}</span></p>"
                "<table><tr><th>thesis</th><th>palpate</th></tr><tr>"
                "<td><pre>"
                f"{_h.escape(json.dumps(it.thesis, indent=1, default=json_default))}"
                "</pre></td><td><pre>"
                f"{_h.escape(json.dumps(it.palpate, indent=1, default=json_default))}"
                "</pre></td>"
                "</tr></table>"
                + (f"<p>{_h.escape(it.explanation)}</p>" if it.explanation else "") + figs)
        sections.append((f"{it.id}: {it.title}", body))
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(render_html("palpate: reproduction of the thesis", sections),
                       encoding="utf-8")
    return path
