"""Every public function documents its parameters (numpydoc).

The public API is what each capability package exports (its ``__all__``; ``palpate.errors`` and
``palpate.models`` by their public names) and the public methods of the classes among it. For
each public function, method and class constructor, the docstring parsed by
:mod:`numpydoc.docscrape` must have a Parameters section that names every parameter of the
signature:

* ``self`` and ``cls`` are not parameters to document;
* ``*args`` / ``**kwargs`` are parameters like the others: they are documented under their name,
  with or without the stars (``**options : ...``);
* a class's constructor parameters are documented in the class docstring (numpydoc's style) or
  in ``__init__``'s; for a dataclass or a NamedTuple, whose ``__init__`` is generated from its
  fields, an Attributes section naming the fields counts too;
* a function without parameters needs a docstring, no Parameters section;
* what a class inherits from outside palpate (``dict.get``, ``Exception.__init__``, a
  NamedTuple's ``_replace``) is not palpate's to document.

``PENDING`` lists the functions, in modules that are being split on other branches, that do not
pass yet: they are expected failures until the split lands and their docstrings are completed.
"""
import dataclasses
import importlib
import inspect

import pytest

from conftest import import_extra

NumpyDocString = import_extra("numpydoc", "docscrape").NumpyDocString

PACKAGES = ("scenario", "simulation", "estimation", "detection", "models", "recordings",
            "identification", "service", "database", "thesis", "plots", "studies", "cli",
            "errors")

#: Public names whose docstrings miss parameters, defined in modules being split (see the
#: module docstring): xfail(strict=False) until the split has landed. Empty: every split so
#: far has landed and its docstrings are complete.
PENDING: set = set()


def _own(obj):
    """The function under ``obj`` (a staticmethod, classmethod, or numba dispatcher's
    ``py_func``), or None when it is not a function of palpate."""
    if isinstance(obj, (staticmethod, classmethod)):
        obj = obj.__func__
    obj = getattr(obj, "py_func", obj)  # a numba dispatcher documents its Python function
    if not inspect.isfunction(obj):
        return None
    return obj if (obj.__module__ or "").startswith("palpate") else None


def _is_record(cls):
    return dataclasses.is_dataclass(cls) or (issubclass(cls, tuple) and hasattr(cls, "_fields"))


def _public_api():
    """``{public name: (kind, object)}`` with kind "function", "class" or "method"."""
    api, seen = {}, set()
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(f"palpate.{pkg_name}")
        names = getattr(pkg, "__all__", None)
        if names is None:
            names = [n for n, v in vars(pkg).items() if not n.startswith("_")
                     and getattr(v, "__module__", None) == pkg.__name__]
        for name in names:
            obj = getattr(pkg, name)
            public = f"palpate.{pkg_name}.{name}"
            if inspect.isclass(obj):
                if not obj.__module__.startswith("palpate") or obj in seen:
                    continue
                seen.add(obj)
                api[public] = ("class", obj)
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    func = _own(member)
                    if func is not None and func not in seen:
                        seen.add(func)
                        api[f"{public}.{attr}"] = ("method", func)
            else:
                func = _own(obj)
                if func is not None and func not in seen:
                    seen.add(func)
                    api[public] = ("function", func)
    return api


API = _public_api()


def _documented(doc, sections=("Parameters",)):
    names = set()
    for section in sections:
        for param in doc[section]:
            for name in param.name.split(","):
                names.add(name.strip().lstrip("*"))
    return names


def _parameters(func):
    sig = inspect.signature(func)
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def missing_parameters(kind, obj):
    """The parameters that ``obj``'s docstring does not name (``["<no docstring>"]`` when it
    has none); an empty list when it documents them all."""
    if kind == "class":
        owner = next((c for c in obj.__mro__ if "__init__" in c.__dict__), None)
        init = owner.__dict__["__init__"] if owner is not None else None
        own_init = _own(init) if init is not None else None
        record = _is_record(obj)
        if own_init is None and not record:
            return [] if inspect.getdoc(obj) else ["<no docstring>"]
        params = _parameters(obj)
        if not params:
            return [] if inspect.getdoc(obj) else ["<no docstring>"]
        sections = ("Parameters", "Attributes") if record else ("Parameters",)
        documented = set()
        # an __init__ inherited from a palpate class is documented where it is defined
        inherited = owner if owner is not obj and own_init is not None else None
        for source in (obj, own_init, inherited):
            text = inspect.getdoc(source) if source is not None else None
            if source is own_init and text == inspect.getdoc(object.__init__):
                text = None
            if text:
                documented |= _documented(NumpyDocString(text), sections)
        if not documented and not inspect.getdoc(obj):
            return ["<no docstring>"]
        return [p for p in params if p not in documented]
    text = obj.__doc__
    if not text or not text.strip():
        return ["<no docstring>"]
    params = _parameters(obj)
    if not params:
        return []
    documented = _documented(NumpyDocString(inspect.cleandoc(text)))
    return [p for p in params if p not in documented]


def _cases():
    for name, (kind, obj) in sorted(API.items()):
        marks = [pytest.mark.xfail(strict=False, reason="pending: module being split")] \
            if name in PENDING else []
        yield pytest.param(name, kind, obj, id=name, marks=marks)


def test_the_public_api_is_found():
    assert "palpate.identification.identify" in API
    assert "palpate.estimation.Estimator.update" in API
    assert "palpate.recordings.read_recording" in API
    assert len(API) > 150


def test_pending_names_exist():
    assert PENDING <= set(API), sorted(PENDING - set(API))


@pytest.mark.parametrize("name, kind, obj", list(_cases()))
def test_documents_every_parameter(name, kind, obj):
    missing = missing_parameters(kind, obj)
    assert not missing, f"{name}: the docstring's Parameters section does not name {missing}"
