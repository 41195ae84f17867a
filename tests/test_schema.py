"""The experiment schema exported as JSON Schema (utpp.sim.config.json_schema).

``jsonschema`` is not a dependency, so the schema is checked with a small validator of the
keywords it uses (below), which is itself tested on what it must refuse.
"""

from __future__ import annotations

import json
import math
import tomllib
from typing import Any

import pytest

from utpp.errors import ConfigError
from utpp.sim.config import (
    JSON_SCHEMA_DIALECT,
    dump_config,
    json_schema,
    load_config,
    parse_config,
)
from utpp.sim.examples import EXAMPLES
from utpp.sim.scenarios import paper_config

KEYWORDS = {
    "$schema", "title", "type", "properties", "additionalProperties", "required", "enum",
    "const", "default", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "anyOf",
    "items", "minItems", "maxItems", "if", "else", "propertyNames",
}  # fmt: skip
_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
}


def errors(schema: dict[str, Any], value: Any, where: str = "") -> list[str]:
    """What ``value`` breaks of ``schema`` (draft 2020-12, the keywords of KEYWORDS)."""
    assert set(schema) <= KEYWORDS, set(schema) - KEYWORDS
    out: list[str] = []
    if "anyOf" in schema and all(errors(s, value, where) for s in schema["anyOf"]):
        out.append(f"{where}: matches no alternative")
    kinds = schema.get("type")
    if kinds is not None:
        kinds = [kinds] if isinstance(kinds, str) else kinds
        if not any(_TYPES[k](value) for k in kinds):
            return [*out, f"{where}: {value!r} is not {kinds}"]
    if "const" in schema and value != schema["const"]:
        out.append(f"{where}: {value!r} != {schema['const']!r}")
    if "enum" in schema and value not in schema["enum"]:
        out.append(f"{where}: {value!r} not in {schema['enum']}")
    if _TYPES["number"](value):
        for key, ok in (
            ("minimum", lambda b: value >= b),
            ("maximum", lambda b: value <= b),
            ("exclusiveMinimum", lambda b: value > b),
            ("exclusiveMaximum", lambda b: value < b),
        ):
            if key in schema and not ok(schema[key]):
                out.append(f"{where}: {value!r} breaks {key} {schema[key]}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        out += [f"{where}.{k}: missing" for k in schema.get("required", ()) if k not in value]
        for key, item in value.items():
            if key in props:
                out += errors(props[key], item, f"{where}.{key}")
            elif schema.get("additionalProperties", True) is False:
                out.append(f"{where}.{key}: not allowed")
        names = schema.get("propertyNames", {}).get("enum")
        out += [f"{where}.{k}: not allowed" for k in value if names is not None and k not in names]
    if "if" in schema and errors(schema["if"], value, where):  # the condition fails: else
        out += errors(schema.get("else", {}), value, where)
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", math.inf):
            out.append(f"{where}: {len(value)} items")
        if "items" in schema:
            for i, item in enumerate(value):
                out += errors(schema["items"], item, f"{where}[{i}]")
    return out


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    s = json_schema()
    assert json.loads(json.dumps(s)) == s  # plain JSON
    return s


def test_the_schema_is_draft_2020_12_with_every_section(schema) -> None:
    assert schema["$schema"] == JSON_SCHEMA_DIALECT
    assert JSON_SCHEMA_DIALECT == "https://json-schema.org/draft/2020-12/schema"
    assert set(schema["properties"]) == {
        "road", "vehicle", "controller", "ut", "uncertainty", "noise", "estimator", "simulation",
        "speed_profile",
    }  # fmt: skip
    controller = schema["properties"]["controller"]["properties"]
    assert controller["type"]["enum"] == [
        "pp", "utpp", "mc-pp", "ci-pp", "stanley", "rear-wheel", "lqr", "mpc", "python",
    ]  # fmt: skip
    assert controller["samples"] == {"type": "integer", "minimum": 1, "default": 1000}
    assert controller["confidence"]["exclusiveMaximum"] == 1
    alpha = schema["properties"]["ut"]["properties"]["alpha"]
    assert (alpha["minimum"], alpha["maximum"], alpha["default"]) == (1e-4, 1e4, 1e-3)
    speed = schema["properties"]["vehicle"]["properties"]["speed"]
    assert speed["exclusiveMinimum"] == 0.0 and speed["maximum"] == 1e3


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_every_bundled_example_validates(schema, path) -> None:
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    assert errors(schema, raw) == []
    resolved = tomllib.loads(dump_config(load_config(path)))  # defaults filled in
    assert errors(schema, resolved) == []


@pytest.mark.parametrize("road", ["straight", "circle"])
def test_the_paper_scenarios_validate(schema, road) -> None:
    config = paper_config(road, "utpp_with_noise", steps=10, runs=1, seed=0)
    assert errors(schema, tomllib.loads(dump_config(config))) == []


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ('[controller]\ntype = "nmpc"', ".controller.type: 'nmpc' not in"),
        ("[controller]\nsamples = 0", ".controller.samples: 0 breaks minimum 1"),
        ("[controller]\nsamples = 1.5", ".controller.samples: 1.5 is not ['integer']"),
        ("[vehicle]\nspeed = 0", ".vehicle.speed: 0 breaks exclusiveMinimum"),
        ("[vehicle]\nwheel_base = 1", ".vehicle.wheel_base: not allowed"),
        ("[ut]\nalpha = true", ".ut.alpha: True is not ['number']"),
        ("[uncertainty.vehicle]\ncovariance = [[1, 0], [0, 1]]", ".uncertainty.vehicle:"),
        ('[road]\ntype = "opendrive"', ".road: matches no alternative"),
        ('[road]\ntype = "circle"\nslope = 1', ".road: matches no alternative"),
        ("[simulaton]\nsteps = 3", ".simulaton: not allowed"),
    ],
)
def test_what_the_parser_refuses_the_schema_refuses(schema, text, problem) -> None:
    raw = tomllib.loads(text)
    with pytest.raises(ConfigError):
        parse_config(raw)
    found = errors(schema, raw)
    assert any(problem in e for e in found), found
