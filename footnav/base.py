"""Algorithms as small parameter objects (gaitmap/scikit-learn style).

An algorithm is a dataclass whose fields are its parameters; nested algorithms (a
filter's zero-velocity detector) are parameters too. Running it stores results as
attributes with a trailing underscore (``trajectory_``, ``stance_``) and returns
``self``. :meth:`Algorithm.set_params` accepts ``detector__threshold=...`` to reach
into nested parameter objects, which is what ``footnav run --set`` uses.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import math
from typing import Any

import numpy as np

from footnav.errors import ConfigError

_TRUE = ("true", "yes", "on", "1")
_FALSE = ("false", "no", "off", "0")


def parse_bool(value: Any, setting: str) -> bool:
    """A boolean setting from a bool, 0/1, or text true/false/yes/no/on/off/1/0
    (any case); anything else is a one-line :class:`ConfigError` naming the
    setting and the value (never ``bool("False")``, which is True)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        low = value.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
    raise ConfigError(f"setting {setting!r} is a boolean (true/false, yes/no, on/off, 1/0), got {value!r}")


#: the largest magnitude a numeric setting may take: no footnav setting comes near
#: it in its SI unit, and squares of larger values overflow in the filters
MAX_SETTING_MAGNITUDE = 1e15


def annotation_parts(annotation: Any) -> set[str]:
    """The type names of a setting's annotation: ``"float | None"`` → {"float", "None"}."""
    if isinstance(annotation, type):
        return {annotation.__name__}
    return {p.strip().removeprefix("typing.") for p in str(annotation).split("|")}


def checked_number(owner: str, setting: str, annotation: Any, value: Any) -> Any:
    """``value`` for a setting annotated as a plain number (``float``, ``int``,
    optionally ``| None`` / ``| bool``), checked: a finite real of magnitude at
    most :data:`MAX_SETTING_MAGNITUDE`, an integral one for an ``int`` (returned as
    int). Anything else is a :class:`ConfigError` naming ``owner`` and ``setting``.
    Settings of other types (and text for a setting that also takes ``str``) pass
    unchanged, for the algorithm's own checks."""
    parts = annotation_parts(annotation)
    if not parts & {"float", "int"} or parts - {"float", "int", "None", "bool", "str"}:
        return value
    if value is None and "None" in parts or isinstance(value, bool) and "bool" in parts:
        return value
    if isinstance(value, str) and "str" in parts:
        return value
    kind = "an integer" if "float" not in parts else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}: {setting} must be {kind}, got {value!r}")
    if not math.isfinite(value) or abs(value) > MAX_SETTING_MAGNITUDE:
        raise ConfigError(f"{owner}: {setting} must be {kind} of magnitude at most {MAX_SETTING_MAGNITUDE:g}, "
                          f"got {value!r}")
    if "float" not in parts:
        if int(value) != value:
            raise ConfigError(f"{owner}: {setting} must be an integer, got {value!r}")
        return int(value)
    return value


class Algorithm:
    """Mixin for dataclass parameter objects."""

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Parameters as a JSON-friendly dict; nested algorithms as dicts with ``"name"``."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if not f.init:
                continue
            val = getattr(self, f.name)
            if deep and isinstance(val, Algorithm):
                val = {"name": getattr(val, "name", type(val).__name__), **val.get_params()}
            out[f.name] = val
        return out

    def set_params(self, **params: Any):
        """Set parameters in place (``a__b=v`` sets ``b`` of parameter object ``a``);
        unknown names raise :class:`ConfigError`. Returns ``self``."""
        fields = {f.name: f for f in dataclasses.fields(self) if f.init}  # type: ignore[arg-type]
        names = set(fields)
        for key, value in params.items():
            head, _, rest = key.partition("__")
            if head not in names:
                raise ConfigError(
                    f"{type(self).__name__} has no setting {head!r}; settings are {sorted(names)}"
                )
            if rest:
                inner = getattr(self, head)
                if not isinstance(inner, Algorithm):
                    raise ConfigError(f"setting {head!r} of {type(self).__name__} has no sub-settings")
                inner.set_params(**{rest: value})
            else:
                if isinstance(value, str) and fields[head].type in (bool, "bool"):
                    value = parse_bool(value, f"{type(self).__name__}.{head}")  # "False" must not mean True
                value = checked_number(getattr(self, "name", None) or type(self).__name__, head,
                                       fields[head].type, value)
                setattr(self, head, value)
        validate = getattr(self, "__post_init__", None)
        if validate is not None:
            validate()
        return self

    def clone(self):
        """A deep copy of the parameters without any results (trailing ``_``
        attributes), nested parameter objects' results included."""
        new = copy.deepcopy(self)
        _drop_results(new)
        return new


def _drop_results(obj: "Algorithm") -> None:
    for key in [k for k in vars(obj) if k.endswith("_") and not k.startswith("_")]:
        delattr(obj, key)
    for value in vars(obj).values():
        if isinstance(value, Algorithm):
            _drop_results(value)


def as_parameter_object(value, cls, owner: str, setting: str):
    """An optional nested-algorithm setting from what a user may give: None or
    False (off, None), True (``cls()`` with defaults), a dict of ``cls``'s
    parameters (``--set setting='{"key": 1}'``; a ``"name"`` key from
    :meth:`Algorithm.get_params` is ignored) or a ``cls`` instance. Anything else,
    or an unknown parameter, is a :class:`ConfigError` naming ``owner`` and
    ``setting``."""
    if value is None or value is False:
        return None
    if value is True:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        params = {k: v for k, v in value.items() if k != "name"}
        try:
            return cls(**params)
        except TypeError:
            known = sorted(f.name for f in dataclasses.fields(cls))
            raise ConfigError(f"{owner}: {setting} takes {known}, got {sorted(params)}") from None
    raise ConfigError(f"{owner}: {setting} must be true, false, a dict of settings or a {cls.__name__}, got {value!r}")


def lazy_attributes(package: str, names: dict[str, str]):
    """A module ``__getattr__`` (PEP 562) for ``package``: each public name in
    ``names`` (name → module) is imported from its module on first access, so
    importing the package stays light (no numba or gtsam until a class is used)."""

    def __getattr__(name: str):
        if name in names:
            return getattr(importlib.import_module(names[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


class Registry(dict):
    """Name → plug-in, the one registry mechanism (estimators, detectors, readers,
    fusions, sensor models).

    A dict whose values are the registered objects or lazy ``"module:attr"``
    references, resolved by :meth:`load` on first use so that listing names never
    imports gtsam or numba. ``kind`` names the plug-in kind in errors;
    ``unavailable`` is raised (a :class:`ConfigError` subclass) when a registered
    module of footnav is missing from this build.
    """

    def __init__(self, kind: str, entries: dict | None = None, unavailable: type[ConfigError] = ConfigError):
        super().__init__(entries or {})
        self.kind = kind
        self.unavailable = unavailable

    def register(self, name: str, target: Any = None):
        """Register ``target`` (object or ``"module:attr"``) under ``name``; without
        ``target`` a decorator. Returns ``target``."""
        if target is None:
            return lambda obj: self.register(name, obj)
        self[name] = target
        return target

    def load(self, name: str) -> Any:
        """The registered object (a lazy reference imported now); an unknown name is
        a :class:`ConfigError` listing the known ones."""
        if name not in self:
            raise ConfigError(f"unknown {self.kind} {name!r}; choose from {', '.join(self)}")
        entry = self[name]
        if not isinstance(entry, str):
            return entry
        import importlib

        module, _, attr = entry.partition(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.split(".")[0] == "footnav":
                raise self.unavailable(f"{self.kind} {name!r} is not available in this build") from None
            raise
        return getattr(mod, attr)

    def create(self, name: str, **params: Any):
        """An instance of the class registered under ``name`` with ``params`` set
        (:meth:`Algorithm.set_params`, so unknown settings fail here)."""
        obj = self.load(name)()
        if params:
            obj.set_params(**params)
        return obj
