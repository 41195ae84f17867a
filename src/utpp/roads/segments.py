"""Reference-line geometry records of ASAM OpenDRIVE, parameterized by arc length.

Each class models one ``<geometry>`` record of a road's ``<planView>`` (ASAM OpenDRIVE 1.8,
section "Geometry"): a start pose ``(x0, y0, heading0)`` [m, m, rad], a ``length`` [m] and one
of the shapes of the sections "Straight line", "Arc", "Spiral", "Cubic polynomial" (``poly3``,
deprecated since OpenDRIVE 1.6 but still read) and "Parametric cubic curve" (``paramPoly3``).

All evaluation methods take the local station ``s`` [m], the arc length measured from the start
of the record, as a scalar or an array of any shape, and are vectorized over it:

- ``point(s)`` -> array ``(..., 2)`` of global ``(x, y)`` [m],
- ``heading(s)`` -> array ``(...)`` [rad], counterclockwise from the global x axis, not wrapped,
- ``curvature(s)`` -> array ``(...)`` [1/m], signed, positive for a left turn,
- ``curvature_rate(s)`` -> array ``(...)`` [1/m^2], the derivative of the curvature along ``s``,
- ``end_point``, ``end_heading``, ``end_pose`` for ``s = length``.

Stations may lie up to :data:`S_TOLERANCE` outside ``[0, length]`` and are then evaluated by the
same formula (extrapolation); stations further out, or not finite, raise :class:`ValueError`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.roads.keys import curvature

__all__ = [
    "S_TOLERANCE",
    "ArcSegment",
    "LineSegment",
    "ParamPoly3Segment",
    "Poly3Segment",
    "Segment",
    "SpiralSegment",
    "as_stations",
]

FloatArray = NDArray[np.float64]

S_TOLERANCE: Final[float] = 1e-3
"""How far [m] a station may lie outside ``[0, length]`` and still be evaluated."""

# A spiral whose curvature changes by less than this over its length [rad, (1/m) * m] is an arc.
_CONSTANT_CURVATURE_TOL: Final[float] = 1e-12
# The Fresnel form is used while the Fresnel arguments stay small: both the distance from the
# spiral's points to its zero-curvature point, max|kappa| / |rate| [m], and the Fresnel length
# sqrt(pi / |rate|) [m] bound its rounding error (about 1e-16 times these lengths).
_FRESNEL_MAX_SHIFT: Final[float] = 1e3
_FRESNEL_MAX_SCALE: Final[float] = 1e4
# The largest turning [rad] of a near-arc spiral: a road table (utpp.roads.table) holds at
# most 2**19 pieces of less than 0.5 rad each, so a record turning more cannot be tracked.
_MAX_TURN: Final[float] = 2.0**18
# Gauss-Legendre rule shared by all quadratures of this module.
_GL_ORDER: Final[int] = 16
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_ORDER)
_GL_X.setflags(write=False)
_GL_W.setflags(write=False)
# Arc-length tables: panel tolerance (relative), refinement limits, Newton iterations.
_PANEL_RTOL: Final[float] = 1e-14
_MAX_PANELS: Final[int] = 100_000
_NEWTON_MAX_ITER: Final[int] = 30


def as_stations(s: ArrayLike, length: float, name: str = "s") -> FloatArray:
    """Convert stations to a float64 array and check they lie on ``[0, length]``.

    Parameters
    ----------
    s : array_like
        Stations [m], any shape.
    length : float
        Length of the curve [m].
    name : str, optional
        Name of the argument, used in error messages.

    Returns
    -------
    numpy.ndarray
        ``s`` as a float64 array of the same shape.

    Raises
    ------
    ValueError
        If a station is not finite or lies more than :data:`S_TOLERANCE` outside
        ``[0, length]``.
    """
    arr = np.asarray(s, dtype=np.float64)
    if arr.size == 0:
        return arr
    if not np.all(np.isfinite(arr)):
        bad = float(arr[~np.isfinite(arr)].flat[0])
        raise ValueError(f"{name} must be finite [m], got {bad!r}")
    lo, hi = float(arr.min()), float(arr.max())
    if lo < -S_TOLERANCE or hi > length + S_TOLERANCE:
        raise ValueError(
            f"{name} must lie within [0, {length!r}] m (tolerance {S_TOLERANCE} m), "
            f"got values in [{lo!r}, {hi!r}]"
        )
    return arr


def _set_real(obj: object, name: str, unit: str) -> float:
    """Store ``obj.name`` as a finite Python float or raise a ValueError naming it."""
    value = getattr(obj, name)
    owner = type(obj).__name__
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} must be a real number [{unit}], got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{owner}.{name} must be finite [{unit}], got {number!r}")
    object.__setattr__(obj, name, number)
    return number


def _set_curvature(obj: object, name: str) -> float:
    """Store ``obj.name`` as a finite curvature [1/m] within the shared range
    (:data:`utpp.roads.keys.MAX_CURVATURE`) or raise a ValueError naming it."""
    value = _set_real(obj, name, "1/m")
    problem = curvature(value)
    if problem is not None:
        raise ValueError(f"{type(obj).__name__}.{name} = {value!r}: {problem}")
    return value


def _stack(x: FloatArray, y: FloatArray) -> FloatArray:
    """``np.stack([x, y], axis=-1)``, filled in place (a road's reading evaluates thousands of
    single points, where ``np.stack``'s own work dominates)."""
    if type(x) is np.float64 and type(y) is np.float64:  # one point
        return np.array((x, y))
    shape = np.shape(x)
    if shape != np.shape(y):
        return np.stack([x, y], axis=-1)  # raises as np.stack does
    out = np.empty((*shape, 2), dtype=np.result_type(x, y))
    out[..., 0] = x
    out[..., 1] = y
    return out


def _arc_point(
    x0: float, y0: float, heading0: float, curvature: float, s: FloatArray
) -> FloatArray:
    """Point of a circular arc (or line, for zero curvature) at station ``s``.

    Uses the chord form ``chord = 2 sin(k s / 2) / k = s sinc(k s / (2 pi))`` in the direction
    ``heading0 + k s / 2``, which has no cancellation for small ``k s``.
    """
    chord = s * np.sinc(curvature * s / (2.0 * np.pi))
    direction = heading0 + 0.5 * curvature * s
    return _stack(x0 + chord * np.cos(direction), y0 + chord * np.sin(direction))


@dataclass(frozen=True)
class Segment(ABC):
    """Base class of the planView geometry records (ASAM OpenDRIVE section "Geometry").

    Parameters
    ----------
    x0, y0 : float
        Start point of the record in the global (inertial) frame [m].
    heading0 : float
        Heading of the record's start frame [rad], counterclockwise from the x axis.
    length : float
        Arc length of the record [m], > 0.
    """

    x0: float
    y0: float
    heading0: float
    length: float

    kind: ClassVar[str] = ""
    """OpenDRIVE element name of the shape (``line``, ``arc``, ...)."""

    def __post_init__(self) -> None:
        _set_real(self, "x0", "m")
        _set_real(self, "y0", "m")
        _set_real(self, "heading0", "rad")
        length = _set_real(self, "length", "m")
        if length <= 0.0:
            raise ValueError(f"{type(self).__name__}.length must be > 0 m, got {length!r}")

    # -- public, validated evaluation ------------------------------------------------------
    def point(self, s: ArrayLike) -> FloatArray:
        """Global position at local station ``s``.

        Parameters
        ----------
        s : array_like
            Local stations [m], any shape, within ``[0, length]``.

        Returns
        -------
        numpy.ndarray
            Array of shape ``(..., 2)`` with ``(x, y)`` [m].
        """
        return self._point(as_stations(s, self.length))

    def heading(self, s: ArrayLike) -> FloatArray:
        """Heading of the tangent at local station ``s`` [rad], not wrapped to (-pi, pi]."""
        return self._heading(as_stations(s, self.length))

    def curvature(self, s: ArrayLike) -> FloatArray:
        """Signed curvature at local station ``s`` [1/m], positive when turning left."""
        return self._curvature(as_stations(s, self.length))

    def curvature_rate(self, s: ArrayLike) -> FloatArray:
        """Derivative of the curvature along the station, d(kappa)/ds [1/m^2]."""
        return self._curvature_rate(as_stations(s, self.length))

    @property
    def arc_length_scale(self) -> float:
        """Arc length of the curve per metre of station, ``|d point / ds|`` [1].

        1 for every shape except a :class:`ParamPoly3Segment` whose ``length`` differs from the
        arc length of its curve; the heading then changes at ``arc_length_scale * curvature``.
        """
        return 1.0

    @property
    def start_point(self) -> FloatArray:
        """Position at ``s = 0`` [m], shape ``(2,)`` (differs from ``(x0, y0)`` for poly3 ``a``)."""
        return self._point(np.asarray(0.0))

    @property
    def end_point(self) -> FloatArray:
        """Position at ``s = length`` [m], shape ``(2,)``."""
        return self._point(np.asarray(self.length))

    @property
    def end_heading(self) -> float:
        """Heading at ``s = length`` [rad]."""
        return float(self._heading(np.asarray(self.length)))

    @property
    def end_pose(self) -> tuple[float, float, float]:
        """End pose ``(x [m], y [m], heading [rad])`` at ``s = length``."""
        x, y = self.end_point
        return float(x), float(y), self.end_heading

    # -- unvalidated evaluation, implemented by the shapes ---------------------------------
    @abstractmethod
    def _point(self, s: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _heading(self, s: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _curvature(self, s: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _curvature_rate(self, s: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class LineSegment(Segment):
    """Straight line (ASAM OpenDRIVE section "Straight line", element ``<line>``).

    Parameters
    ----------
    x0, y0, heading0, length
        Start pose [m, m, rad] and length [m], see :class:`Segment`.
    """

    kind: ClassVar[str] = "line"

    def _point(self, s: FloatArray) -> FloatArray:
        return _stack(self.x0 + s * math.cos(self.heading0), self.y0 + s * math.sin(self.heading0))

    def _heading(self, s: FloatArray) -> FloatArray:
        return np.full_like(s, self.heading0)

    def _curvature(self, s: FloatArray) -> FloatArray:
        return np.zeros_like(s)

    def _curvature_rate(self, s: FloatArray) -> FloatArray:
        return np.zeros_like(s)


@dataclass(frozen=True)
class ArcSegment(Segment):
    """Circular arc of constant curvature (ASAM OpenDRIVE section "Arc", element ``<arc>``).

    Parameters
    ----------
    x0, y0, heading0, length
        Start pose [m, m, rad] and length [m], see :class:`Segment`.
    curv : float
        Constant signed curvature [1/m] (``@curvature``), positive for a left turn; 0 gives a
        straight line. Named ``curv`` (like ``SpiralSegment.curv_start``) because
        ``curvature`` is the evaluation method shared by all segments.
    """

    curv: float

    kind: ClassVar[str] = "arc"

    def __post_init__(self) -> None:
        super().__post_init__()
        _set_curvature(self, "curv")

    def _point(self, s: FloatArray) -> FloatArray:
        return _arc_point(self.x0, self.y0, self.heading0, self.curv, s)

    def _heading(self, s: FloatArray) -> FloatArray:
        return self.heading0 + self.curv * s

    def _curvature(self, s: FloatArray) -> FloatArray:
        return np.full_like(s, self.curv)

    def _curvature_rate(self, s: FloatArray) -> FloatArray:
        return np.zeros_like(s)


@dataclass(frozen=True)
class SpiralSegment(Segment):
    r"""Clothoid whose curvature is linear in arc length (ASAM OpenDRIVE section "Spiral").

    Parameters
    ----------
    x0, y0, heading0, length
        Start pose [m, m, rad] and length [m], see :class:`Segment`.
    curv_start, curv_end : float
        Curvature at ``s = 0`` and ``s = length`` [1/m] (``@curvStart``, ``@curvEnd``).

    Notes
    -----
    With rate :math:`c = (\kappa_1 - \kappa_0) / L` the heading is
    :math:`\theta(s) = \theta_0 + \kappa_0 s + c s^2 / 2` and the position is
    :math:`p(s) = p_0 + \int_0^s e^{i\theta(\sigma)} d\sigma` (complex notation).
    Completing the square about the zero-curvature point :math:`\sigma_0 = -\kappa_0 / c`,
    :math:`\theta = \varphi + \tfrac{c}{2} (\sigma - \sigma_0)^2` with
    :math:`\varphi = \theta_0 - \kappa_0^2 / (2c)`. Substituting
    :math:`\tau = (\sigma - \sigma_0) / a`, :math:`a = \sqrt{\pi / |c|}`, gives
    :math:`\tfrac{c}{2} (\sigma - \sigma_0)^2 = \operatorname{sgn}(c) \pi \tau^2 / 2`, hence

    .. math::

        p(s) - p_0 = a e^{i\varphi} \left[ \Delta C + i \operatorname{sgn}(c) \Delta S \right],
        \quad \Delta F = F(\tau(s)) - F(\tau(0)),\ \tau(\sigma) = (\sigma + \kappa_0 / c) / a,

    with the Fresnel integrals :math:`S, C` of ``scipy.special.fresnel``. A negative rate only
    flips the sign of :math:`\Delta S`; a non-zero start curvature only shifts the argument.

    That closed form loses digits when the Fresnel arguments are large (a spiral far from its
    zero-curvature point, ``max|kappa| / |c| > 1e3 m``, or a tiny rate, ``sqrt(pi/|c|) > 1e4 m``):
    the rounding error is about 1e-16 times these lengths, plus the error of the huge phase
    ``kappa0**2 / (2 c)``. There the spiral is evaluated as the arc of curvature ``curv_start``
    plus the correction :math:`\int_0^s e^{i(\theta_0 + \kappa_0\sigma)}(e^{ic\sigma^2/2} - 1)
    d\sigma`, a small smooth integral computed by composite 16-point Gauss-Legendre quadrature
    (panels of at most about 1 rad of phase), which is accurate to rounding. Its values at the
    panel breaks are tabulated once, so a point costs one panel however far the spiral turns;
    a near-arc spiral turning by more than 2**18 rad is refused (no road table holds it).

    Both curvatures must lie within ``[-1e3, 1e3]`` 1/m
    (:data:`utpp.roads.keys.MAX_CURVATURE`), as the curvature of an :class:`ArcSegment`.

    When ``|curv_end - curv_start| * length < 1e-12`` (esmini writes arcs as such spirals) the
    record is evaluated exactly as an :class:`ArcSegment` of the mean curvature (a
    :class:`LineSegment` if both curvatures are 0).
    """

    curv_start: float
    curv_end: float

    kind: ClassVar[str] = "spiral"

    _rate: float = field(init=False, repr=False, compare=False)
    _mode: str = field(init=False, repr=False, compare=False)
    _constant: Segment | None = field(init=False, repr=False, compare=False)
    _panels: int = field(init=False, repr=False, compare=False)
    _cumulative: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        k0 = _set_curvature(self, "curv_start")
        k1 = _set_curvature(self, "curv_end")
        rate = (k1 - k0) / self.length
        constant: Segment | None = None
        panels = 0
        if k0 == k1 or abs(k1 - k0) * self.length < _CONSTANT_CURVATURE_TOL:
            mode = "constant"
            mean = 0.5 * (k0 + k1)
            if mean == 0.0:
                constant = LineSegment(self.x0, self.y0, self.heading0, self.length)
            else:
                constant = ArcSegment(self.x0, self.y0, self.heading0, self.length, mean)
        elif (
            max(abs(k0), abs(k1)) <= _FRESNEL_MAX_SHIFT * abs(rate)
            and math.sqrt(math.pi / abs(rate)) <= _FRESNEL_MAX_SCALE
        ):
            mode = "fresnel"
        else:
            mode = "near_arc"
            phase = (abs(k0) + 0.5 * abs(k1 - k0)) * self.length
            if phase > _MAX_TURN:
                raise ValueError(
                    f"SpiralSegment (curv_start = {k0!r}, curv_end = {k1!r}, length = "
                    f"{self.length!r}) turns by {phase:.3g} rad, more than {_MAX_TURN:.3g} rad "
                    "(no road table resolves it: its pieces turn by less than 0.5 rad each)"
                )
            panels = 1 + math.ceil(phase)
        object.__setattr__(self, "_rate", rate)
        object.__setattr__(self, "_mode", mode)
        object.__setattr__(self, "_constant", constant)
        object.__setattr__(self, "_panels", panels)
        if mode == "near_arc":
            object.__setattr__(self, "_cumulative", self._near_arc_table())

    @property
    def rate(self) -> float:
        """Curvature rate ``(curv_end - curv_start) / length`` [1/m^2]."""
        return self._rate

    def _point(self, s: FloatArray) -> FloatArray:
        if self._constant is not None:
            return self._constant._point(s)
        if self._mode == "fresnel":
            return self._fresnel_point(s)
        return self._near_arc_point(s)

    def _fresnel_point(self, s: FloatArray) -> FloatArray:
        from scipy.special import fresnel  # here: scipy.special is slow to import

        rate = self._rate
        sign = 1.0 if rate > 0.0 else -1.0
        scale = math.sqrt(math.pi / abs(rate))
        shift = self.curv_start / rate  # distance from the zero-curvature point to s = 0 [m]
        s_start, c_start = fresnel(shift / scale)
        s_end, c_end = fresnel((s + shift) / scale)
        d_c = c_end - c_start
        d_s = sign * (s_end - s_start)
        phi = self.heading0 - 0.5 * self.curv_start * shift
        cos_phi, sin_phi = math.cos(phi), math.sin(phi)
        x = self.x0 + scale * (cos_phi * d_c - sin_phi * d_s)
        y = self.y0 + scale * (sin_phi * d_c + cos_phi * d_s)
        return _stack(x, y)

    def _correction(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """``(..., 2)``: the integral of ``e^{i(theta0 + kappa0 sigma)} (e^{i c sigma^2 / 2}
        - 1)`` over ``[lo, hi]`` by one 16-point Gauss-Legendre panel."""
        half = 0.5 * (hi - lo)
        sigma = (0.5 * (hi + lo))[..., None] + half[..., None] * _GL_X
        theta = self.heading0 + self.curv_start * sigma
        q = 0.5 * self._rate * sigma * sigma
        re = -2.0 * np.sin(0.5 * q) ** 2  # Re(exp(iq) - 1), without cancellation
        im = np.sin(q)
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        return _stack(
            half * ((cos_t * re - sin_t * im) @ _GL_W), half * ((sin_t * re + cos_t * im) @ _GL_W)
        )

    def _near_arc_table(self) -> FloatArray:
        """The correction integral from 0 to each panel break ``j L / panels``, ``(panels +
        1, 2)``: panels of at most about 1 rad of phase, integrated in chunks (bounded
        memory)."""
        n = self._panels
        width = self.length / n
        out = np.zeros((n + 1, 2))
        chunk = 1 << 14
        total = np.zeros(2)
        for start in range(0, n, chunk):
            j = np.arange(start, min(start + chunk, n), dtype=np.float64)
            part = self._correction(j * width, (j + 1.0) * width)
            sums = np.cumsum(part, axis=0) + total
            out[start + 1 : start + 1 + len(j)] = sums
            total = sums[-1]
        return out

    def _near_arc_point(self, s: FloatArray) -> FloatArray:
        """The arc of ``curv_start`` plus the correction: its tabulated value at the panel
        break below ``s`` and one panel from there (the cost of a point does not grow with
        the spiral's turning)."""
        base = _arc_point(self.x0, self.y0, self.heading0, self.curv_start, s)
        width = self.length / self._panels
        panel = np.clip(np.floor(s / width), 0, self._panels - 1)
        j = panel.astype(np.intp)
        lo = panel * width
        return base + self._cumulative[j] + self._correction(lo, s)

    def _heading(self, s: FloatArray) -> FloatArray:
        if self._constant is not None:
            return self._constant._heading(s)
        return self.heading0 + s * (self.curv_start + 0.5 * self._rate * s)

    def _curvature(self, s: FloatArray) -> FloatArray:
        if self._constant is not None:
            return self._constant._curvature(s)
        return self.curv_start + self._rate * s

    def _curvature_rate(self, s: FloatArray) -> FloatArray:
        if self._constant is not None:
            return self._constant._curvature_rate(s)
        return np.full_like(s, self._rate)


# -- parametric cubics ----------------------------------------------------------------------


def _cubic(coef: tuple[float, float, float, float], p: FloatArray) -> FloatArray:
    a, b, c, d = coef
    return a + p * (b + p * (c + p * d))


def _cubic_d1(coef: tuple[float, float, float, float], p: FloatArray) -> FloatArray:
    _, b, c, d = coef
    return b + p * (2.0 * c + 3.0 * d * p)


def _cubic_d2(coef: tuple[float, float, float, float], p: FloatArray) -> FloatArray:
    _, _, c, d = coef
    return 2.0 * c + 6.0 * d * p


def _gauss_legendre(
    func: Callable[[FloatArray], FloatArray], lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Integral of ``func`` over ``[lo, hi]`` elementwise, by the 16-point Gauss-Legendre rule."""
    half = 0.5 * (hi - lo)
    nodes = (0.5 * (hi + lo))[..., None] + half[..., None] * _GL_X
    return half * (func(nodes) @ _GL_W)


class _CubicSpeed:
    """Speed ``|d(u, v)/dp|`` of a parametric cubic (a picklable callable)."""

    __slots__ = ("cu", "cv")

    def __init__(
        self, cu: tuple[float, float, float, float], cv: tuple[float, float, float, float]
    ) -> None:
        self.cu = cu
        self.cv = cv

    def __call__(self, p: FloatArray) -> FloatArray:
        return np.hypot(_cubic_d1(self.cu, p), _cubic_d1(self.cv, p))


class _ArcLengthMap:
    """Arc length ``S(p) = int_0^p speed`` of a curve and its inverse, vectorized.

    The parameter range ``[0, p_end]`` is cut into panels, bisected until the 16-point
    Gauss-Legendre rule on a panel agrees with the rule on its two halves to ``1e-14``
    relative; ``S`` at the panel breaks is tabulated. ``S(p)`` is the tabulated value at the
    panel start plus one Gauss-Legendre integral over the rest. The inverse starts from linear
    interpolation in the table and runs Newton iterations ``p -= (S(p) - s) / speed(p)``,
    safeguarded by bisection inside the bracketing panel, to about 1e-15 relative.
    """

    __slots__ = ("breaks", "cumulative", "speed", "total")

    def __init__(self, speed: Callable[[FloatArray], FloatArray], p_end: float, owner: str):
        self.speed = speed
        breaks = np.linspace(0.0, p_end, 9)
        while True:
            lo, hi = breaks[:-1], breaks[1:]
            mid = 0.5 * (lo + hi)
            whole = _gauss_legendre(speed, lo, hi)
            halves = _gauss_legendre(speed, lo, mid) + _gauss_legendre(speed, mid, hi)
            bad = np.abs(whole - halves) > _PANEL_RTOL * np.abs(halves)
            bad &= (hi - lo) > 1e-12 * p_end
            if not bad.any():
                break
            if breaks.size + int(bad.sum()) > _MAX_PANELS:
                raise ValueError(f"{owner}: the arc-length integral does not converge")
            breaks = np.sort(np.concatenate([breaks, mid[bad]]))
        nodes = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * _GL_X
        mean_speed = float(halves.sum()) / p_end
        if not np.all(np.isfinite(halves)) or float(speed(nodes).min()) <= 1e-12 * mean_speed:
            raise ValueError(f"{owner}: the curve is degenerate (its speed |d(u,v)/dp| vanishes)")
        self.breaks = breaks
        self.cumulative = np.concatenate([[0.0], np.cumsum(halves)])
        self.total = float(self.cumulative[-1])

    def _panel(self, values: FloatArray, table: FloatArray) -> NDArray[np.intp]:
        index = np.searchsorted(table, values, side="right") - 1
        return np.clip(index, 0, self.breaks.size - 2)

    def length_at(self, p: FloatArray) -> FloatArray:
        """Arc length from 0 to ``p``."""
        k = self._panel(p, self.breaks)
        return self.cumulative[k] + _gauss_legendre(self.speed, self.breaks[k], p)

    def invert(self, target: FloatArray) -> FloatArray:
        """Parameter ``p`` with ``S(p) = target``."""
        k = self._panel(target, self.cumulative)
        b_lo, b_hi = self.breaks[k], self.breaks[k + 1]
        c_lo, c_hi = self.cumulative[k], self.cumulative[k + 1]
        p = b_lo + (target - c_lo) / (c_hi - c_lo) * (b_hi - b_lo)
        last = self.breaks.size - 2
        lo = np.where((k == 0) & (target < 0.0), -np.inf, b_lo)
        hi = np.where((k == last) & (target > self.total), np.inf, b_hi)
        tol = 4.0 * np.finfo(np.float64).eps * max(1.0, float(self.breaks[-1]))
        for _ in range(_NEWTON_MAX_ITER):
            residual = self.length_at(p) - target
            lo = np.where(residual < 0.0, np.maximum(lo, p), lo)
            hi = np.where(residual > 0.0, np.minimum(hi, p), hi)
            step = residual / self.speed(p)
            new = p - step
            outside = ~((new >= lo) & (new <= hi)) & np.isfinite(lo) & np.isfinite(hi)
            new = np.where(outside, 0.5 * (lo + hi), new)
            done = np.all(np.abs(new - p) <= tol)
            p = new
            if done:
                return p
        raise ArithmeticError("arc-length inversion did not converge")  # pragma: no cover


@dataclass(frozen=True)
class _CubicCurveSegment(Segment):
    """Shared evaluation of poly3 and paramPoly3: ``(u(p), v(p))`` cubic in a parameter ``p``.

    Subclasses set ``_cu``, ``_cv`` (coefficients ``a, b, c, d`` of ``u`` and ``v``), ``_map``
    (arc length over ``p``) and ``_stretch`` (curve arc length per unit of station).
    """

    _cu: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)
    _cv: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)
    _map: _ArcLengthMap = field(init=False, repr=False, compare=False)
    _stretch: float = field(init=False, repr=False, compare=False)

    def _init_curve(
        self,
        cu: tuple[float, float, float, float],
        cv: tuple[float, float, float, float],
        p_end: float,
        stretch_to_end: bool,
    ) -> None:
        arc_map = _ArcLengthMap(_CubicSpeed(cu, cv), p_end, type(self).__name__)
        stretch = arc_map.total / self.length if stretch_to_end else 1.0
        object.__setattr__(self, "_cu", cu)
        object.__setattr__(self, "_cv", cv)
        object.__setattr__(self, "_map", arc_map)
        object.__setattr__(self, "_stretch", stretch)

    @property
    def arc_length_scale(self) -> float:
        """Arc length of the curve per metre of station, ``|d point / ds|`` [1]."""
        return self._stretch

    def parameter(self, s: ArrayLike) -> FloatArray:
        """Curve parameter (``u`` for poly3, ``p`` for paramPoly3) at local station ``s`` [m]."""
        return self._parameter(as_stations(s, self.length))

    def _parameter(self, s: FloatArray) -> FloatArray:
        return self._map.invert(s * self._stretch)

    def _derivatives(self, s: FloatArray) -> tuple[FloatArray, ...]:
        p = self._parameter(s)
        return (
            _cubic_d1(self._cu, p),
            _cubic_d1(self._cv, p),
            _cubic_d2(self._cu, p),
            _cubic_d2(self._cv, p),
        )

    def _point(self, s: FloatArray) -> FloatArray:
        p = self._parameter(s)
        u, v = _cubic(self._cu, p), _cubic(self._cv, p)
        cos_h, sin_h = math.cos(self.heading0), math.sin(self.heading0)
        return _stack(self.x0 + u * cos_h - v * sin_h, self.y0 + u * sin_h + v * cos_h)

    def _heading(self, s: FloatArray) -> FloatArray:
        du, dv, _, _ = self._derivatives(s)
        return self.heading0 + np.arctan2(dv, du)

    def _curvature(self, s: FloatArray) -> FloatArray:
        du, dv, ddu, ddv = self._derivatives(s)
        return (du * ddv - dv * ddu) / np.hypot(du, dv) ** 3

    def _curvature_rate(self, s: FloatArray) -> FloatArray:
        # kappa = N / D^1.5 with N = u'v'' - v'u'', D = u'^2 + v'^2 (derivatives in p), so
        # dkappa/dp = N' / D^1.5 - 1.5 N D' / D^2.5 with N' = u'v''' - v'u''' (the u''v'' terms
        # cancel) and D' = 2 (u'u'' + v'v''); dp/ds = stretch / sqrt(D).
        du, dv, ddu, ddv = self._derivatives(s)
        dddu, dddv = 6.0 * self._cu[3], 6.0 * self._cv[3]
        n = du * ddv - dv * ddu
        dn = du * dddv - dv * dddu
        d = du * du + dv * dv
        dd = 2.0 * (du * ddu + dv * ddv)
        dkappa_dp = dn / d**1.5 - 1.5 * n * dd / d**2.5
        return dkappa_dp * self._stretch / np.sqrt(d)


@dataclass(frozen=True)
class Poly3Segment(_CubicCurveSegment):
    """Cubic polynomial ``v(u)`` in the start frame (ASAM OpenDRIVE "Cubic polynomial").

    The local frame has its origin at ``(x0, y0)`` and its u axis along ``heading0``; the curve
    is ``v(u) = a + b u + c u^2 + d u^3`` for ``u`` from 0 to :attr:`u_end`. The parameter ``u``
    is not arc length: the station is ``s(u) = int_0^u sqrt(1 + v'(x)^2) dx``, tabulated by
    adaptive 16-point Gauss-Legendre quadrature and inverted by Newton iterations (see
    :meth:`parameter`); :attr:`u_end` is the ``u`` with ``s(u) = length``.

    Parameters
    ----------
    x0, y0, heading0, length
        Start pose [m, m, rad] and arc length [m], see :class:`Segment`.
    a, b, c, d : float
        Coefficients of ``v(u)`` [m], [1], [1/m], [1/m^2].
    """

    a: float
    b: float
    c: float
    d: float

    kind: ClassVar[str] = "poly3"

    def __post_init__(self) -> None:
        super().__post_init__()
        cv = (
            _set_real(self, "a", "m"),
            _set_real(self, "b", "1"),
            _set_real(self, "c", "1/m"),
            _set_real(self, "d", "1/m^2"),
        )
        # s(u) >= u, so u_end <= length and [0, length] brackets the whole record.
        self._init_curve((0.0, 1.0, 0.0, 0.0), cv, self.length, stretch_to_end=False)

    @property
    def u_end(self) -> float:
        """Local ``u`` [m] at the end of the record, where the arc length equals ``length``."""
        return float(self._parameter(np.asarray(self.length)))


@dataclass(frozen=True)
class ParamPoly3Segment(_CubicCurveSegment):
    """Parametric cubic curve ``(u(p), v(p))`` (ASAM OpenDRIVE "Parametric cubic curve").

    ``u(p) = aU + bU p + cU p^2 + dU p^3`` and ``v(p) = aV + ... + dV p^3`` in the start frame
    (origin ``(x0, y0)``, u axis along ``heading0``); ``p`` runs over ``[0, length]`` for
    ``p_range="arcLength"`` and over ``[0, 1]`` for ``p_range="normalized"``.

    Station mapping: ``p`` is never assumed equal to ``s``. The true arc length ``S(p)`` of the
    curve is integrated from the speed ``|d(u, v)/dp|`` (adaptive Gauss-Legendre), and the
    station ``s`` maps to the ``p`` with ``S(p) = s * curve_length / length``, so ``s = length``
    is exactly the end of the parameter range, as in esmini. When the ``length`` attribute
    equals the curve's arc length, as the standard requires, ``s`` is exactly arc length;
    otherwise stations are arc length scaled by ``length / curve_length`` (see
    :attr:`curve_length`; 1 + 4e-7 on esmini's e6mini.xodr).

    Parameters
    ----------
    x0, y0, heading0, length
        Start pose [m, m, rad] and length [m], see :class:`Segment`.
    aU, bU, cU, dU, aV, bV, cV, dV : float
        Coefficients of ``u(p)`` and ``v(p)``; for ``arcLength`` in [m], [1], [1/m], [1/m^2],
        for ``normalized`` all in [m].
    p_range : {"arcLength", "normalized"}
        Range of the parameter ``p`` (attribute ``@pRange``).
    """

    aU: float
    bU: float
    cU: float
    dU: float
    aV: float
    bV: float
    cV: float
    dV: float
    p_range: str

    kind: ClassVar[str] = "paramPoly3"
    P_RANGES: ClassVar[tuple[str, str]] = ("arcLength", "normalized")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.p_range not in self.P_RANGES:
            raise ValueError(
                f"ParamPoly3Segment.p_range must be one of {self.P_RANGES}, got {self.p_range!r}"
            )
        units = ("m", "1", "1/m", "1/m^2") if self.p_range == "arcLength" else ("m",) * 4
        au, bu, cu, du = (_set_real(self, f"{n}U", u) for n, u in zip("abcd", units, strict=True))
        av, bv, cv, dv = (_set_real(self, f"{n}V", u) for n, u in zip("abcd", units, strict=True))
        self._init_curve((au, bu, cu, du), (av, bv, cv, dv), self.p_end, stretch_to_end=True)

    @property
    def p_end(self) -> float:
        """Upper end of the parameter range: ``length`` or 1."""
        return self.length if self.p_range == "arcLength" else 1.0

    @property
    def curve_length(self) -> float:
        """True arc length of the curve over ``[0, p_end]`` [m]."""
        return self._map.total
