"""The controller registry: one entry per controller class, read by the experiment schema,
:func:`utpp.sim.config.build_experiment`, ``utpp compare``'s controller specs and the
compiled loop (:func:`utpp.controllers.compiled.controller_vector`).

A controller class declares itself with four members and one call:

``type``
    ``ClassVar[str]``: the name of ``[controller] type = "..."`` and of the controller specs
    of ``utpp compare --controllers``.
``keys``
    ``ClassVar[Mapping[str, Mapping[str, Key]]]``: the keys it reads, by section
    (``"controller"`` or ``"ut"``), each a :class:`~utpp.roads.keys.Key` with its type,
    default and check. A key two controllers read is declared by both with the same
    :class:`~utpp.roads.keys.Key` (share the mapping); the experiment schema is the union.
``from_experiment(settings)``
    A classmethod building the controller from the resolved experiment
    (:class:`ExperimentSettings`); raises :class:`~utpp.errors.ConfigError` naming the key.
``pack(ctrl)``
    Writes its parameters into the zeroed controller vector ``ctrl`` (the ``C_*`` slots and
    the :class:`~utpp.kernels.codes.ControlLaw` of :mod:`utpp.kernels.codes`) and returns its
    own covariance factor (3, 3), or None when it has none.

and ``register(cls)`` (also usable as a class decorator). This module imports no controller:
each controller module registers its classes, :mod:`utpp.controllers` imports them all.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from utpp.errors import ConfigError
from utpp.roads.keys import Key

if TYPE_CHECKING:
    from utpp.uncertainty.unscented import PoseCovariance

__all__ = [
    "KEY_SECTIONS",
    "REQUIRED",
    "ExperimentSettings",
    "controller_class",
    "controller_types",
    "lookup",
    "register",
    "registered",
    "section_keys",
    "unregister",
]

KEY_SECTIONS = ("controller", "ut")
"""The experiment-file sections a controller may declare keys in."""

REQUIRED = ("type", "keys", "from_experiment", "pack")
"""What a controller class declares to be registered (module docstring)."""

T = TypeVar("T", bound=type)

_BY_NAME: dict[str, type] = {}


@dataclass(frozen=True)
class ExperimentSettings:
    """What a controller is built from: the resolved sections of an experiment file (every
    key present, defaults filled in and checked) and the quantities derived from them.

    Attributes
    ----------
    vehicle : Mapping
        ``[vehicle]`` (``wheelbase`` [m], ``speed`` [m/s], ``max_steer_deg`` [deg] if given).
    controller : Mapping
        ``[controller]``.
    ut : Mapping
        ``[ut]``.
    covariance : PoseCovariance
        ``Sigma = Sigma_V + Sigma_R`` of ``[uncertainty.vehicle]`` and ``[uncertainty.road]``
        [m, m, rad] (paper eq. 3).
    filtered : bool
        Whether a filter (``[estimator] type = "ukf"``) supplies the pose covariance.
    """

    vehicle: Mapping[str, Any]
    controller: Mapping[str, Any]
    ut: Mapping[str, Any]
    covariance: PoseCovariance
    filtered: bool = False

    @property
    def steer_limit(self) -> float | None:
        """``[vehicle] max_steer_deg`` in radians, or None when not given."""
        limit = self.vehicle.get("max_steer_deg")
        return None if limit is None else math.radians(limit)


def _missing(cls: type) -> list[str]:
    return [name for name in REQUIRED if not hasattr(cls, name)]


def register(cls: T) -> T:
    """Enter a controller class in the registry under its ``type``; returns the class.

    Raises
    ------
    ConfigError
        Naming the class and what is wrong: a missing member of :data:`REQUIRED`, a ``type``
        that is not a non-empty string or is taken by another class, a key section other
        than :data:`KEY_SECTIONS`, a key that is not a :class:`~utpp.roads.keys.Key`,
        or a key another controller declares differently.
    """
    where = f"{getattr(cls, '__qualname__', cls)!r}"
    if not isinstance(cls, type):
        raise ConfigError(f"register({cls!r}): expected a class")
    missing = _missing(cls)
    if missing:
        raise ConfigError(f"{where}: cannot register a controller without {', '.join(missing)}")
    name = cls.type
    if not isinstance(name, str) or not name or name != name.strip() or "," in name or ":" in name:
        raise ConfigError(
            f"{where}.type = {name!r}: must be a non-empty string without spaces at its ends, "
            "',' or ':'"
        )
    taken = _BY_NAME.get(name)
    if taken is not None and taken is not cls:
        raise ConfigError(f"{where}.type = {name!r}: already the type of {taken.__qualname__}")
    keys = cls.keys
    if not isinstance(keys, Mapping):
        raise ConfigError(f"{where}.keys: must be a mapping of section to keys, got {keys!r}")
    for section, entries in keys.items():
        if section not in KEY_SECTIONS:
            raise ConfigError(
                f"{where}.keys[{section!r}]: unknown section (allowed: {', '.join(KEY_SECTIONS)})"
            )
        for key, declared in entries.items():
            if not isinstance(declared, Key):
                raise ConfigError(f"{where}.keys[{section!r}][{key!r}]: must be a Key")
            if section == "controller" and key in _RESERVED_KEYS:
                raise ConfigError(
                    f"{where}.keys['controller'][{key!r}]: reserved by the experiment schema"
                )
            other = _declared(section, key, exclude=cls)
            if other is not None and other[1] != declared:
                raise ConfigError(
                    f"{where}.keys[{section!r}][{key!r}]: declared differently by "
                    f"{other[0].__qualname__} (share one Key)"
                )
    _BY_NAME[name] = cls
    return cls


def unregister(name: str) -> type:
    """Remove the controller type ``name`` from the registry (a test's own controller, for
    instance); returns its class.

    Raises
    ------
    ConfigError
        ``name`` is not registered.
    """
    cls = controller_class(name)
    del _BY_NAME[name]
    return cls


_RESERVED_KEYS = ("type", "lookahead_point")  # [controller] keys of the schema itself


def _declared(section: str, key: str, exclude: type) -> tuple[type, Key] | None:
    for cls in _BY_NAME.values():
        if cls is not exclude and key in cls.keys.get(section, {}):
            return cls, cls.keys[section][key]
    return None


def controller_types() -> tuple[str, ...]:
    """The registered ``type`` names, in registration order."""
    return tuple(_BY_NAME)


def registered() -> Mapping[str, type]:
    """The registered classes by ``type`` name (a read-only copy)."""
    return dict(_BY_NAME)


def controller_class(name: str) -> type:
    """The class registered as ``name``.

    Raises
    ------
    ConfigError
        ``unknown controller type 'name' (allowed: ...)``.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(
            f"unknown controller type {name!r} (allowed: {', '.join(_BY_NAME)})"
        ) from None


def section_keys(section: str) -> dict[str, Key]:
    """The union of the keys the registered controllers declare in ``section``, in
    registration order (a key declared by several controllers once)."""
    out: dict[str, Key] = {}
    for cls in _BY_NAME.values():
        for key, declared in cls.keys.get(section, {}).items():
            out.setdefault(key, declared)
    return out


def lookup(controller: object) -> type:
    """The registered class of ``controller``: its own class or the nearest registered base
    class (a subclass of a registered controller packs as its base).

    Raises
    ------
    ConfigError
        ``not a utpp controller``: for an object with a ``steer`` method, which of
        :data:`REQUIRED` its class lacks, or that it is not registered.
    """
    registered_classes = set(_BY_NAME.values())
    for cls in type(controller).__mro__:
        if cls in registered_classes:
            return cls
    kind = type(controller)
    if not callable(getattr(controller, "steer", None)):
        raise ConfigError(f"not a utpp controller: {controller!r}")
    missing = _missing(kind)
    what = (
        f"its class lacks {', '.join(missing)}"
        if missing
        else f"{kind.__qualname__} declares "
        "all of type, keys, from_experiment and pack but is not registered"
    )
    raise ConfigError(
        f"not a utpp controller: {kind.__qualname__} has a steer method, but the compiled "
        f"loop steers registered controllers only ({what}; see "
        "utpp.controllers.registry and utpp.controllers.register)"
    )
