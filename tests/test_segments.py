"""Tests of utpp.roads.segments: planView geometry records against independent references."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import IntegrationWarning, quad

from utpp.roads.segments import (
    S_TOLERANCE,
    ArcSegment,
    LineSegment,
    ParamPoly3Segment,
    Poly3Segment,
    Segment,
    SpiralSegment,
)


def _quad(func, lo: float, hi: float) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)  # roundoff notes at 1e-14
        return quad(func, lo, hi, epsabs=1e-14, epsrel=1e-14, limit=500)[0]


def integrated_point(segment: Segment, s: float) -> np.ndarray:
    """Start point plus the integral of the unit tangent (cos h, sin h) over [0, s]."""
    dx = _quad(lambda u: math.cos(float(segment.heading(u))), 0.0, s)
    dy = _quad(lambda u: math.sin(float(segment.heading(u))), 0.0, s)
    return segment.start_point + segment.arc_length_scale * np.array([dx, dy])


def normalized_param_poly3(
    u: tuple[float, ...], v: tuple[float, ...], x0=5.0, y0=-3.0, hdg=0.7
) -> ParamPoly3Segment:
    """A normalized paramPoly3 whose length attribute is its true arc length (by quad)."""

    def speed(p: float) -> float:
        du = u[1] + 2 * u[2] * p + 3 * u[3] * p * p
        dv = v[1] + 2 * v[2] * p + 3 * v[3] * p * p
        return math.hypot(du, dv)

    length = _quad(speed, 0.0, 1.0)
    return ParamPoly3Segment(x0, y0, hdg, length, *u, *v, p_range="normalized")


SEGMENTS = {
    "line": LineSegment(1.0, -2.0, 0.3, 50.0),
    "arc_left": ArcSegment(1.0, 2.0, 0.3, 100.0, 0.02),
    "arc_right_big_turn": ArcSegment(-4.0, 7.0, -2.0, 100.0, -0.05),
    "spiral_from_zero": SpiralSegment(50.0, 0.0, 0.0, 50.0, 0.0, 7e-3),
    "spiral_negative_rate_offset_start": SpiralSegment(3.0, -1.0, 2.0, 20.0, 0.0133, 0.00667),
    "spiral_sign_change": SpiralSegment(0.0, 0.0, 1.0, 200.0, -0.01, 0.02),
    "spiral_right_to_zero": SpiralSegment(374.1, 315.9, -0.874, 66.7, -0.01, -0.0),
    "spiral_sharp_junction": SpiralSegment(133.0, -98.1, 4.28, 3.9268, 1e-9, -0.18425),
    "spiral_near_arc_tight": SpiralSegment(0.0, 0.0, 0.0, 10.0, 0.2, 0.2 + 1e-7),
    "spiral_near_arc_long": SpiralSegment(0.0, 0.0, 0.5, 1000.0, 0.01, 0.011),
    "spiral_near_line": SpiralSegment(0.0, 0.0, 0.0, 100.0, -1e-9, -1e-9 - 1e-11),
    "poly3_gentle": Poly3Segment(1.0, 2.0, 0.5, 30.0, 0.0, 0.1, 0.02, -0.001),
    "poly3_offset_start": Poly3Segment(0.0, 0.0, 0.0, 10.0, 0.3, -0.5, 0.3, -0.05),
    "param_poly3_normalized": normalized_param_poly3(
        (0.0, 30.0, 5.0, -2.0), (0.0, 0.0, 12.0, -4.0)
    ),
    "param_poly3_loop_back": normalized_param_poly3((1.0, 20.0, 0.0, -25.0), (0.5, 0.0, 15.0, 0.0)),
    "param_poly3_arc_length_e6mini": ParamPoly3Segment(
        0.0,
        0.0,
        1.5674402,
        152.143549105,
        0.0,
        1.00000040103,
        0.0,
        -4.07e-11,
        0.0,
        -4.8e-17,
        0.0,
        -4.49466e-08,
        p_range="arcLength",
    ),
}
STATIONS = np.linspace(0.0, 1.0, 7)


def derivative(func, s: np.ndarray, delta: float) -> np.ndarray:
    """Fourth-order central difference of ``func`` at ``s``."""
    near = func(s + delta) - func(s - delta)
    far = func(s + 2 * delta) - func(s - 2 * delta)
    return (8 * near - far) / (12 * delta)


@pytest.mark.parametrize("name", SEGMENTS)
def test_point_matches_integrated_heading(name: str) -> None:
    segment = SEGMENTS[name]
    s = STATIONS * segment.length
    points = segment.point(s)
    expected = np.array([integrated_point(segment, si) for si in s])
    error = np.abs(points - expected).max()
    assert error < 1e-9, f"{name}: max deviation {error:.3e} m from quad of (cos h, sin h)"


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    curv_start=st.floats(-0.3, 0.3),
    log_change=st.floats(-13.0, -0.5),
    negative=st.booleans(),
    length=st.floats(0.5, 800.0),
)
def test_random_spirals_match_integrated_heading(
    curv_start: float, log_change: float, negative: bool, length: float
) -> None:
    # curvature changes from 1e-13 (arc-like, ill-conditioned Fresnel form) to 0.3 [1/m]
    curv_end = curv_start + (-1.0 if negative else 1.0) * 10.0**log_change
    length = min(length, 40.0 / max(abs(curv_start), abs(curv_end), 1e-3))  # <= 40 rad
    spiral = SpiralSegment(12.0, -7.0, 2.5, length, curv_start, curv_end)
    for s in (0.37 * length, length):
        error = np.abs(spiral.point(s) - integrated_point(spiral, s)).max()
        assert error < 1e-9, f"{spiral}: {error:.3e} m at s = {s}"


@pytest.mark.parametrize("name", SEGMENTS)
def test_curvature_matches_finite_difference_of_heading(name: str) -> None:
    segment = SEGMENTS[name]
    delta = 1e-4 * segment.length
    s = np.linspace(2 * delta, segment.length - 2 * delta, 9)
    expected = derivative(segment.heading, s, delta) / segment.arc_length_scale
    np.testing.assert_allclose(segment.curvature(s), expected, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("name", SEGMENTS)
def test_curvature_rate_matches_finite_difference_of_curvature(name: str) -> None:
    segment = SEGMENTS[name]
    delta = 1e-4 * segment.length
    s = np.linspace(2 * delta, segment.length - 2 * delta, 9)
    expected = derivative(segment.curvature, s, delta)
    np.testing.assert_allclose(segment.curvature_rate(s), expected, rtol=1e-8, atol=1e-13)


@pytest.mark.parametrize("name", ["arc_left", "arc_right_big_turn"])
def test_arc_end_point_is_on_the_closed_form_circle(name: str) -> None:
    arc = SEGMENTS[name]
    k = arc.curv
    centre = np.array([arc.x0 - math.sin(arc.heading0) / k, arc.y0 + math.cos(arc.heading0) / k])
    end_heading = arc.heading0 + k * arc.length
    expected = centre + np.array([math.sin(end_heading), -math.cos(end_heading)]) / k
    np.testing.assert_allclose(arc.end_point, expected, rtol=0, atol=1e-12)
    assert arc.end_heading == pytest.approx(end_heading, abs=1e-15)
    radius = np.hypot(*(arc.point(np.linspace(0, arc.length, 11)) - centre).T)
    np.testing.assert_allclose(radius, 1 / abs(k), rtol=1e-13)


def test_line_end_pose() -> None:
    line = SEGMENTS["line"]
    x, y, heading = line.end_pose
    assert (x, y) == pytest.approx((1.0 + 50 * math.cos(0.3), -2.0 + 50 * math.sin(0.3)), abs=1e-12)
    assert heading == 0.3
    assert line.curvature(10.0) == 0.0


@pytest.mark.parametrize("curvature", [0.0184, -0.18425292330779514, 1e-9])
@pytest.mark.parametrize("offset", [0.0, 2e-14])
def test_spiral_with_constant_curvature_is_an_arc(curvature: float, offset: float) -> None:
    # parking_demo.xodr writes arcs as spirals with curvStart == curvEnd.
    spiral = SpiralSegment(126.8, -103.0, 3.07, 4.598, curvature, curvature + offset)
    arc = ArcSegment(126.8, -103.0, 3.07, 4.598, curvature + offset / 2)
    s = np.linspace(0.0, 4.598, 13)
    np.testing.assert_allclose(spiral.point(s), arc.point(s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(spiral.heading(s), arc.heading(s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(spiral.curvature(s), arc.curvature(s), rtol=0, atol=1e-15)
    assert np.all(spiral.curvature_rate(s) == 0.0)


def test_spiral_with_zero_curvature_is_a_line() -> None:
    spiral = SpiralSegment(1.0, 2.0, 0.4, 30.0, 0.0, -0.0)
    line = LineSegment(1.0, 2.0, 0.4, 30.0)
    s = np.linspace(0.0, 30.0, 5)
    np.testing.assert_array_equal(spiral.point(s), line.point(s))


def test_spiral_end_heading_and_curvature() -> None:
    spiral = SEGMENTS["spiral_negative_rate_offset_start"]
    expected = 2.0 + 20.0 * (0.0133 + 0.00667) / 2
    assert spiral.end_heading == pytest.approx(expected, abs=1e-14)
    assert float(spiral.curvature(20.0)) == pytest.approx(0.00667, abs=1e-15)
    assert spiral.rate == pytest.approx((0.00667 - 0.0133) / 20.0, rel=1e-15)


@pytest.mark.parametrize("name", ["poly3_gentle", "poly3_offset_start"])
def test_poly3_station_is_arc_length_of_v_of_u(name: str) -> None:
    segment = SEGMENTS[name]

    def speed(u: float) -> float:
        return math.hypot(1.0, segment.b + 2 * segment.c * u + 3 * segment.d * u * u)

    s = STATIONS * segment.length
    u = segment.parameter(s)
    arc = np.array([_quad(speed, 0.0, ui) for ui in u])
    np.testing.assert_allclose(arc, s, rtol=0, atol=1e-12)
    assert segment.u_end == pytest.approx(u[-1], abs=1e-15)


def test_poly3_start_pose_follows_a_and_b() -> None:
    segment = SEGMENTS["poly3_offset_start"]  # a = 0.3, b = -0.5, heading0 = 0
    np.testing.assert_allclose(segment.start_point, [0.0, 0.3], atol=1e-15)
    assert float(segment.heading(0.0)) == pytest.approx(math.atan(-0.5), abs=1e-15)
    assert float(segment.curvature(0.0)) == pytest.approx(0.6 / (1 + 0.25) ** 1.5, rel=1e-13)


def test_param_poly3_arc_length_maps_the_end_to_the_end_of_the_range() -> None:
    segment = SEGMENTS["param_poly3_arc_length_e6mini"]
    assert segment.curve_length - segment.length == pytest.approx(6.5875e-5, rel=1e-3)
    assert float(segment.parameter(segment.length)) == pytest.approx(segment.length, abs=1e-12)
    # stations are arc length scaled by length / curve_length
    s = STATIONS * segment.length
    p = segment.parameter(s)

    def speed(q: float) -> float:
        return math.hypot(segment.bU + 3 * segment.dU * q * q, segment.bV + 3 * segment.dV * q * q)

    arc = np.array([_quad(speed, 0.0, pi) for pi in p])
    np.testing.assert_allclose(arc, s * segment.arc_length_scale, rtol=0, atol=1e-11)


def test_param_poly3_normalized_equals_rescaled_arc_length_range() -> None:
    length = 40.0
    u = (0.0, 1.0, 0.01, -2e-4)
    v = (0.5, 0.05, 3e-3, -1e-4)
    arc_length = ParamPoly3Segment(2.0, 1.0, 0.3, length, *u, *v, p_range="arcLength")
    scaled = [c * length**i for i, c in enumerate(u)] + [c * length**i for i, c in enumerate(v)]
    normalized = ParamPoly3Segment(2.0, 1.0, 0.3, length, *scaled, p_range="normalized")
    s = np.linspace(0.0, length, 9)
    np.testing.assert_allclose(normalized.point(s), arc_length.point(s), rtol=0, atol=1e-11)
    np.testing.assert_allclose(normalized.curvature(s), arc_length.curvature(s), rtol=1e-11)
    np.testing.assert_allclose(normalized.parameter(s), arc_length.parameter(s) / length)


def test_param_poly3_straight_line_has_p_equal_to_s() -> None:
    segment = ParamPoly3Segment(0, 0, 0.25, 12.0, 0, 1, 0, 0, 0, 0, 0, 0, p_range="arcLength")
    s = np.linspace(0, 12.0, 5)
    np.testing.assert_allclose(segment.parameter(s), s, atol=1e-13)
    np.testing.assert_allclose(segment.point(s), LineSegment(0, 0, 0.25, 12.0).point(s), atol=1e-13)


@pytest.mark.parametrize("name", SEGMENTS)
def test_evaluation_is_vectorized_over_any_shape(name: str) -> None:
    segment = SEGMENTS[name]
    s = segment.length * np.array([[0.0, 0.25, 0.5], [0.75, 1.0, 0.1]])
    assert segment.point(s).shape == (2, 3, 2)
    assert segment.heading(s).shape == (2, 3)
    assert segment.curvature(s).shape == (2, 3)
    np.testing.assert_allclose(segment.point(s)[1, 1], segment.end_point, atol=1e-12)
    assert segment.point(0.5 * segment.length).shape == (2,)
    assert segment.heading(0.5 * segment.length).shape == ()
    x, y, heading = segment.end_pose
    np.testing.assert_allclose([x, y], segment.point(segment.length), atol=0)
    assert heading == float(segment.heading(segment.length))


def test_stations_slightly_outside_are_extrapolated_by_the_same_formula() -> None:
    arc = ArcSegment(0.0, 0.0, 0.0, 10.0, 0.1)
    s = 10.0 + 0.5 * S_TOLERANCE
    assert float(arc.heading(s)) == pytest.approx(0.1 * s, abs=1e-15)
    np.testing.assert_allclose(
        arc.point(s), [math.sin(0.1 * s) / 0.1, (1 - math.cos(0.1 * s)) / 0.1]
    )


@pytest.mark.parametrize("bad", [-1.0, 10.0 + 2 * S_TOLERANCE, math.nan, math.inf])
def test_out_of_domain_stations_raise_naming_s(bad: float) -> None:
    spiral = SpiralSegment(0.0, 0.0, 0.0, 10.0, 0.0, 0.1)
    with pytest.raises(ValueError, match=r"^s must"):
        spiral.point(np.array([1.0, bad]))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ArcSegment(0, 0, 0, -1.0, 0.1), "ArcSegment.length must be > 0 m, got -1.0"),
        (lambda: LineSegment(0, 0, 0, 0.0), "LineSegment.length must be > 0 m, got 0.0"),
        (lambda: LineSegment(math.nan, 0, 0, 1.0), "LineSegment.x0 must be finite [m], got nan"),
        (lambda: ArcSegment(0, 0, 0, 1.0, math.inf), "ArcSegment.curv must be finite [1/m]"),
        (
            lambda: SpiralSegment(0, 0, 0, 1.0, "abc", 0.1),
            "SpiralSegment.curv_start must be a real number [1/m], got 'abc'",
        ),
        (
            lambda: ParamPoly3Segment(0, 0, 0, 1.0, 0, 1, 0, 0, 0, 0, 0, 0, p_range="arc"),
            "ParamPoly3Segment.p_range must be one of ('arcLength', 'normalized'), got 'arc'",
        ),
        (
            lambda: ParamPoly3Segment(0, 0, 0, 1.0, 1, 0, 0, 0, 2, 0, 0, 0, p_range="normalized"),
            "ParamPoly3Segment: the curve is degenerate",
        ),
    ],
)
def test_invalid_fields_raise_naming_field_value_and_range(make, message: str) -> None:
    with pytest.raises(ValueError) as excinfo:
        make()
    assert message in str(excinfo.value)


def test_segments_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        SEGMENTS["arc_left"].curv = 0.5  # type: ignore[misc]
