"""The controller registry: one entry per controller class, read by the experiment schema,
:func:`utpp.sim.experiment.build_experiment`, ``utpp compare``'s controller specs and the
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

and ``register(cls)`` (also usable as a class decorator). This module imports no controller.
The built-in types are *declared* at its end (:func:`declare`): their name, their keys
(:mod:`utpp.controllers.keys`) and their class as an entry point ``"module:Class"``, imported
on the first :func:`controller_class` call. So the experiment schema, which reads the types
and their keys, needs neither the classes nor the compiled code (numba) behind them; the
module of a declared class registers the class when it is imported, and
:func:`register` checks that it declares what its declaration says.
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, TypeVar, cast

from utpp import load_entry
from utpp.controllers.keys import CONTROLLER_KEYS
from utpp.errors import ConfigError
from utpp.roads.keys import Key

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from utpp.uncertainty.unscented import PoseCovariance

__all__ = [
    "KEY_SECTIONS",
    "REQUIRED",
    "Declared",
    "ExperimentSettings",
    "controller_class",
    "controller_types",
    "declare",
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


class Controller(Protocol):
    """What a registered controller class declares (module docstring)."""

    type: ClassVar[str]
    keys: ClassVar[Mapping[str, Mapping[str, Key]]]

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> Any:
        """An instance of the class (``Any``: the registry is open to other classes)."""
        ...

    def pack(self, ctrl: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Write the parameters into ``ctrl``; the covariance factor (3, 3) or None."""
        ...


@dataclass(frozen=True)
class Declared:
    """A controller type known by its name, its keys and the entry point of its class, the
    class not imported yet (:func:`declare`).

    Attributes
    ----------
    type : str
        The ``[controller] type`` name.
    keys : Mapping
        The keys the class declares, by section (as its ``keys``).
    entry : str
        ``"module:Class"``: the class, imported by :meth:`load`.
    """

    type: str
    keys: Mapping[str, Mapping[str, Key]]
    entry: str

    @property
    def name(self) -> str:
        """The class's name (``Class`` of the entry point), for messages."""
        return self.entry.partition(":")[2]

    def names(self, cls: builtins.type) -> bool:
        """Whether ``cls`` is the class of the entry point."""
        return self.entry == f"{cls.__module__}:{cls.__qualname__}"

    def load(self) -> builtins.type:
        """Import the entry point's module (which registers the class) and return the class."""
        cls: builtins.type = load_entry(self.entry)
        return cls


_BY_NAME: dict[str, type[Controller] | Declared] = {}


def _name(entry: type[Controller] | Declared) -> str:
    return entry.name if isinstance(entry, Declared) else entry.__qualname__


def _keys(entry: type[Controller] | Declared) -> Mapping[str, Mapping[str, Key]]:
    keys: Mapping[str, Mapping[str, Key]] = entry.keys
    return keys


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
    dt : float
        ``[simulation] dt``, the control period [s] (the discrete LQR's step).
    experiment : Mapping, optional
        The whole resolved experiment as nested tables (what a user's controller's
        ``reset`` gets).
    """

    vehicle: Mapping[str, Any]
    controller: Mapping[str, Any]
    ut: Mapping[str, Any]
    covariance: PoseCovariance
    filtered: bool = False
    dt: float = 0.1
    experiment: Mapping[str, Any] | None = None

    @property
    def steer_limit(self) -> float | None:
        """``[vehicle] max_steer_deg`` in radians, or None when not given."""
        limit = self.vehicle.get("max_steer_deg")
        return None if limit is None else math.radians(limit)


def _missing(cls: type) -> list[str]:
    return [name for name in REQUIRED if not hasattr(cls, name)]


def register(cls: T) -> T:
    """Enter a controller class in the registry under its ``type``; returns the class.

    A class that :func:`declare` declared under its ``type`` (by its entry point) takes the
    place of its declaration, with the keys declared there.

    Raises
    ------
    ConfigError
        Naming the class and what is wrong: a missing member of :data:`REQUIRED`, a ``type``
        that is not a non-empty string or is taken by another class, a key section other
        than :data:`KEY_SECTIONS`, a key that is not a :class:`~utpp.roads.keys.Key`,
        or a key another controller declares differently; for a declared class, keys other
        than its declaration's.
    """
    where = f"{getattr(cls, '__qualname__', cls)!r}"
    if not isinstance(cls, type):
        raise ConfigError(f"register({cls!r}): expected a class")
    missing = _missing(cls)
    if missing:
        raise ConfigError(f"{where}: cannot register a controller without {', '.join(missing)}")
    # _missing found every member of REQUIRED on the class
    controller = cast("type[Controller]", cls)
    name = controller.type
    _check(where, name, controller.keys, controller)
    taken = _BY_NAME.get(name)
    if isinstance(taken, Declared) and taken.names(cls) and taken.keys != controller.keys:
        raise ConfigError(
            f"{where}.keys: not the keys of its declaration {taken.entry!r} (declare them once, "
            "utpp.controllers.keys)"
        )
    _BY_NAME[name] = controller
    return cls


def declare(name: str, keys: Mapping[str, Mapping[str, Key]], entry: str) -> Declared:
    """Enter the controller type ``name`` in the registry without importing its class: its
    ``keys`` (by section, as the class's ``keys``) and the class's entry point
    ``"module:Class"``, imported on the first :func:`controller_class` call. The module must
    define the class with that ``type`` and those ``keys``; importing it registers the class
    (:func:`register`), which replaces the declaration.

    Raises
    ------
    ConfigError
        As :func:`register`, or an entry point that is not ``"module:Class"``.
    """
    declared = Declared(name, keys, entry)
    where = f"declare({name!r})"
    module, _, qualname = entry.partition(":") if isinstance(entry, str) else ("", "", "")
    if not (module and qualname):
        raise ConfigError(f"{where}: entry point {entry!r} must be 'module:Class'")
    _check(where, name, keys, declared)
    _BY_NAME[name] = declared
    return declared


def _check(where: str, name: object, keys: object, owner: type[Controller] | Declared) -> None:
    """The checks of :func:`register` and :func:`declare` on a ``type`` name and ``keys``;
    ``owner`` is what will hold the name (a declaration of it is not "another class")."""
    if not isinstance(name, str) or not name or name != name.strip() or "," in name or ":" in name:
        raise ConfigError(
            f"{where}.type = {name!r}: must be a non-empty string without spaces at its ends, "
            "',' or ':'"
        )
    taken = _BY_NAME.get(name)
    if taken is not None and not _same(taken, owner):
        raise ConfigError(f"{where}.type = {name!r}: already the type of {_name(taken)}")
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
            other = _declared(section, key, exclude=name)
            if other is not None and other[1] != declared:
                raise ConfigError(
                    f"{where}.keys[{section!r}][{key!r}]: declared differently by "
                    f"{_name(other[0])} (share one Key)"
                )


def _same(taken: type[Controller] | Declared, owner: type[Controller] | Declared) -> bool:
    """Whether the registry's ``taken`` is ``owner`` itself, its declaration, or the same
    declaration again."""
    if taken is owner:
        return True
    if isinstance(taken, Declared):
        return taken.names(owner) if isinstance(owner, type) else taken == owner
    return False


def unregister(name: str) -> type[Controller]:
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


def _declared(
    section: str, key: str, exclude: str
) -> tuple[type[Controller] | Declared, Key] | None:
    """A controller other than the type ``exclude`` that declares ``key`` in ``section``,
    with its :class:`Key`."""
    for name, entry in _BY_NAME.items():
        if name != exclude and key in _keys(entry).get(section, {}):
            return entry, _keys(entry)[section][key]
    return None


def controller_types() -> tuple[str, ...]:
    """The registered ``type`` names, in registration order."""
    return tuple(_BY_NAME)


def registered() -> Mapping[str, type[Controller]]:
    """The registered classes by ``type`` name (a copy; the declared classes are imported)."""
    return {name: controller_class(name) for name in tuple(_BY_NAME)}


def controller_class(name: str) -> type[Controller]:
    """The class registered as ``name``; a declared class (:func:`declare`) is imported now.

    Raises
    ------
    ConfigError
        ``unknown controller type 'name' (allowed: ...)``.
    """
    try:
        entry = _BY_NAME[name]
    except KeyError:
        raise ConfigError(
            f"unknown controller type {name!r} (allowed: {', '.join(_BY_NAME)})"
        ) from None
    if isinstance(entry, Declared):
        cls = entry.load()
        if getattr(cls, "type", None) != name or not entry.names(cls):
            raise ConfigError(
                f"controller type {name!r}: its entry point {entry.entry!r} is not a class "
                f"of type {name!r}"
            )
        # what importing its module did, unless the module does not; register raises for a
        # class without every member of REQUIRED
        return register(cast("type[Controller]", cls))
    return entry


def section_keys(section: str) -> dict[str, Key]:
    """The union of the keys the registered controllers declare in ``section``, in
    registration order (a key declared by several controllers once)."""
    out: dict[str, Key] = {}
    for entry in _BY_NAME.values():
        for key, declared in _keys(entry).get(section, {}).items():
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
    # a declared class whose module is not imported has no objects
    registered_classes = {entry for entry in _BY_NAME.values() if isinstance(entry, type)}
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


# -- the built-in controllers, in the order error messages list them ------------------------

declare("pp", CONTROLLER_KEYS["pp"], "utpp.controllers.pure_pursuit:PurePursuit")
declare("utpp", CONTROLLER_KEYS["utpp"], "utpp.controllers.ut_pure_pursuit:UnscentedPurePursuit")
declare("mc-pp", CONTROLLER_KEYS["mc-pp"], "utpp.controllers.baselines:MonteCarloPurePursuit")
declare("ci-pp", CONTROLLER_KEYS["ci-pp"], "utpp.controllers.baselines:ConfidencePurePursuit")
declare("stanley", CONTROLLER_KEYS["stanley"], "utpp.controllers.baselines:Stanley")
declare("rear-wheel", CONTROLLER_KEYS["rear-wheel"], "utpp.controllers.trackers:RearWheelFeedback")
declare("lqr", CONTROLLER_KEYS["lqr"], "utpp.controllers.trackers:LqrSteering")
declare("mpc", CONTROLLER_KEYS["mpc"], "utpp.controllers.mpc:ModelPredictive")
declare("python", CONTROLLER_KEYS["python"], "utpp.controllers.python:PythonController")
