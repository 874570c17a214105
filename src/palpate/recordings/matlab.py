"""MATLAB recordings: v5 files (:func:`scipy.io.loadmat`) and v7.3 files (HDF5, :mod:`h5py`),
read as nested dicts, lists and arrays and addressed by a path into a variable
(``scope.signals[1].values:1``, the short form ``scope.signals[1]:1``, ``data:0``)."""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .table import RecordingTable, column_stats
from .units import parse_unit

__all__ = ["MatTable"]

_PATH_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[\s*(-?\d+)\s*\]|\(\s*(-?\d+)\s*\)")


def _parse_path(spec: str):
    """``scope.signals[1].values:1`` -> (["scope", "signals", 1, "values"], 1)."""
    body, sep, col = spec.strip().rpartition(":") if ":" in spec else (spec.strip(), "", "")
    column = None
    if sep:
        if not col.strip().lstrip("-").isdigit():
            raise ValueError(f"column after ':' must be an integer, got {col!r}")
        column = int(col)
    tokens, pos = [], 0
    while pos < len(body):
        m = _PATH_TOKEN.match(body, pos)
        if not m or (pos == 0 and m.group(1) is None) or m.end() == pos:
            raise ValueError(f"cannot parse the variable path {spec!r} at {body[pos:]!r}")
        if m.group(1) is not None:
            if pos > 0 and body[pos] != ".":
                raise ValueError(f"cannot parse the variable path {spec!r} at {body[pos:]!r}")
            tokens.append(m.group(1))
        else:
            tokens.append(int(m.group(2) if m.group(2) is not None else m.group(3)))
        pos = m.end()
    return tokens, column


def _fmt_path(tokens):
    s = ""
    for t in tokens:
        s += f"[{t}]" if isinstance(t, int) else (("." if s else "") + t)
    return s


class MatTable(RecordingTable):
    """MATLAB v5 (scipy.io.loadmat) and v7.3 (h5py) files, as nested dicts/lists/arrays."""

    def __init__(self, path: Path, v73: bool):
        super().__init__(path)
        self.v73 = v73
        self.format = "mat-v7.3" if v73 else "mat-v5"
        self._vars: dict = {}
        if v73:
            import h5py
            try:
                self._h5 = h5py.File(path, "r")
            except OSError as exc:
                raise RecordingError(f"{path}: not a readable MATLAB v7.3 (HDF5) file: "
                                     f"{exc}") from None
            self.variables = [k for k in self._h5.keys() if not k.startswith("#")]
        else:
            import scipy.io as sio
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    self.variables = [w[0] for w in sio.whosmat(str(path))]
                except Exception:  # whosmat fails on some opaque objects: load everything
                    try:
                        self._vars = {k: v for k, v in sio.loadmat(
                            str(path), simplify_cells=True).items() if not k.startswith("__")}
                    except Exception as exc:  # scipy raises several types on a corrupt file
                        raise RecordingError(f"{path}: not a readable MATLAB .mat file: "
                                             f"{exc}") from None
                    self.variables = list(self._vars)

    def _var(self, name, role):
        if name not in self.variables:
            raise RecordingError(f"{self.path}: --{role}: no variable {name!r} (variables: "
                                 + ", ".join(sorted(set(self.variables))) + ")")
        if name not in self._vars:
            if self.v73:
                self._vars[name] = _h5_to_py(self._h5, self._h5[name])
            else:
                import scipy.io as sio
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self._vars[name] = sio.loadmat(str(self.path), simplify_cells=True,
                                                   variable_names=[name])[name]
        return self._vars[name]

    def column(self, spec, role):
        try:
            tokens, col = _parse_path(str(spec))
        except ValueError as exc:
            raise RecordingError(f"{self.path}: --{role} {spec!r}: {exc}") from None
        node = self._var(tokens[0], role)
        for k, tok in enumerate(tokens[1:], start=1):
            here = _fmt_path(tokens[:k])
            if isinstance(tok, int):
                if isinstance(node, dict):
                    raise RecordingError(f"{self.path}: --{role}: {here} is a structure, not an "
                                         f"array of structures; it has no element [{tok}]")
                seq = node if isinstance(node, list) else (
                    list(node) if isinstance(node, np.ndarray) and node.dtype == object else None)
                if seq is None:
                    raise RecordingError(f"{self.path}: --{role}: {here} is a numeric array; "
                                         f"select a column with ':{tok}' instead of [{tok}]")
                if not -len(seq) <= tok < len(seq):
                    raise RecordingError(f"{self.path}: --{role}: {here}[{tok}] indexes past "
                                         f"the end ({here} has {len(seq)} elements, "
                                         f"0-{len(seq) - 1})")
                node = seq[tok]
            else:
                if not isinstance(node, dict) or tok not in node:
                    fields = ", ".join(node) if isinstance(node, dict) else "none"
                    raise RecordingError(f"{self.path}: --{role}: {here} has no field {tok!r} "
                                         f"(fields: {fields})")
                node = node[tok]
        where = _fmt_path(tokens)
        if isinstance(node, dict) and "values" in node:
            node = node["values"]
            where += ".values"
        if not isinstance(node, np.ndarray) or node.dtype.kind not in "fiub":
            raise RecordingError(f"{self.path}: --{role}: {where} is not a numeric array "
                                 f"({type(node).__name__})")
        a = np.asarray(node, dtype=np.float64)
        if a.ndim == 2 and 1 in a.shape and col is None:
            a = a.reshape(-1)
        if a.ndim == 1:
            if col not in (None, 0):
                raise RecordingError(f"{self.path}: --{role}: {where}:{col} indexes past the end "
                                     f"({where} has 1 column)")
        elif a.ndim == 2:
            if col is None:
                raise RecordingError(f"{self.path}: --{role}: {where} has {a.shape[1]} columns; "
                                     f"choose one with {where}:COLUMN (0-{a.shape[1] - 1})")
            if not -a.shape[1] <= col < a.shape[1]:
                raise RecordingError(f"{self.path}: --{role}: {where}:{col} indexes past the end "
                                     f"({where} has {a.shape[1]} columns, 0-{a.shape[1] - 1})")
            a = a[:, col]
        else:
            raise RecordingError(f"{self.path}: --{role}: {where} has shape {a.shape}; expected "
                                 "a vector or a matrix")
        label = where + (f":{col}" if col is not None else "")
        unit = _mat_unit(self, tokens)
        return np.ascontiguousarray(a), label, unit, (lambda i: f"{label} element {i}")

    def describe(self):
        out = []
        for v in self.variables:
            if v in ("None",):
                continue
            try:
                node = self._var(v, "inspect")
            except Exception:  # opaque MATLAB objects cannot be read: list them as such
                out.append({"path": v, "type": "unreadable"})
                continue
            _walk(v, node, out)
        return {"format": self.format, "variables": out}


def _mat_unit(table, tokens):
    """Unit from a Simulink signal label, e.g. 'Lever positions (rad) master, slave'."""
    try:
        node = table._vars[tokens[0]]
        for tok in tokens[1:]:
            node = node[tok]
        if isinstance(node, dict):
            label = node.get("label")
            if isinstance(label, str):
                return parse_unit(label)[1]
    except (KeyError, IndexError, TypeError):
        pass
    return None


def _walk(path, node, out):
    if isinstance(node, dict):
        label = node.get("label") if isinstance(node.get("label"), str) else None
        for k, v in node.items():
            if k == "values" and label is not None:
                e = _leaf(f"{path}.{k}", v)
                if e:
                    e["label"] = label.strip()
                    e["unit"] = parse_unit(label)[1]
                    out.append(e)
            else:
                _walk(f"{path}.{k}", v, out)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _walk(f"{path}[{i}]", v, out)
    else:
        e = _leaf(path, node)
        if e:
            out.append(e)


def _leaf(path, node):
    if isinstance(node, str):
        return None
    if isinstance(node, (int, float)):
        node = np.asarray(node)
    if isinstance(node, np.ndarray) and node.dtype.kind in "fiub" and node.size:
        e = {"path": path, "shape": list(node.shape), "unit": None}
        if node.size > 1:
            e.update({k: v for k, v in column_stats(node.astype(float)).items() if k != "shape"})
        elif node.size == 1:
            e["value"] = float(node.reshape(-1)[0])
        return e
    return None


def _h5_to_py(f, obj):
    """MATLAB v7.3 (HDF5 layout) -> nested dict/list/ndarray like loadmat(simplify_cells=True)."""
    import h5py
    cls = obj.attrs.get("MATLAB_class", b"")
    cls = cls.decode() if isinstance(cls, bytes) else str(cls)
    if isinstance(obj, h5py.Group):
        fields = {k: obj[k] for k in obj.keys() if not k.startswith("#")}
        refs = [isinstance(d, h5py.Dataset) and d.dtype == h5py.ref_dtype for d in fields.values()]
        if fields and all(refs):  # struct array: every field holds one reference per element
            sizes = {fields[k].size for k in fields}
            if len(sizes) == 1 and sizes.pop() > 1:
                n = next(iter(fields.values())).size
                flat = {k: d[()].reshape(-1, order="F") for k, d in fields.items()}
                return [{k: _h5_to_py(f, f[flat[k][i]]) for k in fields} for i in range(n)]
        return {k: _h5_to_py(f, d) for k, d in fields.items()}
    if obj.dtype == h5py.ref_dtype:
        arr = obj[()]
        items = [_h5_to_py(f, f[r]) for r in arr.reshape(-1, order="F")]
        return items[0] if len(items) == 1 else items
    if obj.attrs.get("MATLAB_empty", 0):
        return np.zeros((0,))
    data = obj[()]
    if cls == "char":
        return "".join(chr(c) for c in np.asarray(data).reshape(-1, order="F"))
    a = np.asarray(data).T  # MATLAB is column-major
    if a.ndim == 2 and 1 in a.shape:
        a = a.reshape(-1)
    if a.ndim == 0 or a.size == 1:
        return a.reshape(()) if a.size == 1 else a
    return a
