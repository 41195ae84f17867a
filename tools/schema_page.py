"""The experiment-file reference page, rendered from :func:`utpp.sim.config.json_schema`.

The schema is defined once, by the parser's own key checks; this page is made from it when the
documentation site builds (``tools/docs_hooks.py`` calls :func:`render`), so it cannot drift
from what ``utpp`` accepts. ``python tools/schema_page.py`` prints it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from typing import Any

INTRO = """\
# Experiment-file reference

Generated from `utpp.sim.config.json_schema()` (what `utpp schema` prints) when this site was
built: every section of an experiment file, its keys, their types, defaults and the ranges or
choices the parser checks. The parser checks more than a schema can say (cross-key rules, a
covariance's symmetry and definiteness, files on disk): a file the parser accepts validates,
not every file that validates parses. Unknown keys are refused.
"""


def _number(value: float | int) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        if abs(value) >= 1e6:
            return f"{value:.0e}".replace("e+0", "e").replace("e+", "e")
        return f"{value:.1f}"
    return str(value)


def _value(value: Any) -> str:
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"`{_number(value)}`"
    return f"`{json.dumps(value)}`"


def _type(spec: dict[str, Any]) -> str:
    if "const" in spec:
        return "string" if isinstance(spec["const"], str) else type(spec["const"]).__name__
    if "anyOf" in spec:
        return " or ".join(sorted({_type(s) for s in spec["anyOf"]}))
    kind = spec.get("type")
    if isinstance(kind, list):
        return " or ".join(kind)
    if kind == "array":
        items = spec.get("items", {})
        inner = "table" if items.get("type") == "object" else _type(items)
        size = ""
        if "minItems" in spec and spec.get("minItems") == spec.get("maxItems"):
            size = f" of {spec['minItems']}"
        elif "minItems" in spec:
            size = f", at least {spec['minItems']}"
        return f"array{size} ({inner})"
    if kind == "object":
        return "table"
    if "enum" in spec:
        return "string"
    return str(kind or "any")


def _allowed(spec: dict[str, Any]) -> str:
    if "const" in spec:
        return f"exactly {_value(spec['const'])}"
    if "enum" in spec:
        return ", ".join(_value(v) for v in spec["enum"])
    if "anyOf" in spec:
        parts = [_allowed(s) for s in spec["anyOf"]]
        return "; or ".join(p for p in parts if p)
    lower = upper = ""
    if spec.get("minimum") is not None:
        lower = f"{_number(spec['minimum'])} <="
    elif spec.get("exclusiveMinimum") is not None:
        lower = f"{_number(spec['exclusiveMinimum'])} <"
    if spec.get("maximum") is not None:
        upper = f"<= {_number(spec['maximum'])}"
    elif spec.get("exclusiveMaximum") is not None:
        upper = f"< {_number(spec['exclusiveMaximum'])}"
    if lower or upper:
        return " ".join(p for p in (lower, "x", upper) if p)
    return ""


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else ""


def _is_table(spec: dict[str, Any]) -> bool:
    """Whether a key's schema is a table, or one of several forms of tables."""
    if spec.get("type") == "object":
        return True
    return "anyOf" in spec and any(s.get("type") == "object" for s in spec["anyOf"])


def _table(title: str, path: str, spec: dict[str, Any], level: int) -> Iterator[str]:
    """One Markdown section for an object schema at ``path`` (``road``, ``uncertainty.vehicle``);
    nested tables get their own section."""
    yield f"{'#' * level} {title}"
    yield ""
    required = set(spec.get("required", ()))
    props: dict[str, Any] = spec.get("properties", {})
    nested: list[tuple[str, dict[str, Any]]] = []
    if props:
        yield "| key | type | default | allowed |"
        yield "| --- | --- | --- | --- |"
        for key, sub in props.items():
            default = (
                _value(sub["default"])
                if "default" in sub
                else ("required" if key in required else "optional")
            )
            yield f"| `{key}` | {_cell(_type(sub))} | {_cell(default)} | {_cell(_allowed(sub))} |"
            if _is_table(sub):
                nested.append((f"{path}.{key}", sub))
            elif sub.get("type") == "array" and _is_table(sub.get("items", {})):
                nested.append((f"[{path}.{key}]", sub["items"]))
        yield ""
    else:
        yield "No keys."
        yield ""
    for name, sub in nested:
        yield from _section(name, sub, level + 1)


def _variant_name(spec: dict[str, Any], index: int) -> str:
    kind = spec.get("properties", {}).get("type", {})
    if "const" in kind:
        keys = [k for k in spec.get("properties", {}) if k != "type"]
        return f'type = "{kind["const"]}" ({", ".join(keys[:3])}{", ..." if len(keys) > 3 else ""})'
    return f"form {index + 1}: " + ", ".join(spec.get("properties", {}))


def _section(name: str, spec: dict[str, Any], level: int) -> Iterator[str]:
    """The section of the table ``name`` (``road``; ``[road.segments]``, an array of tables)."""
    title = f"[{name}]"
    path = name.strip("[]")
    if "anyOf" in spec:
        yield f"{'#' * level} {title}"
        yield ""
        yield f"One of {len(spec['anyOf'])} forms."
        yield ""
        for index, variant in enumerate(spec["anyOf"]):
            yield from _table(f"{title}: {_variant_name(variant, index)}", path, variant, level + 1)
    else:
        yield from _table(title, path, spec, level)


def render(schema: dict[str, Any]) -> str:
    """The Markdown page of an experiment-file JSON schema (:func:`json_schema`'s output)."""
    lines = [INTRO]
    for name, spec in schema["properties"].items():
        lines.extend(_section(name, spec, 2))
    return "\n".join(lines).rstrip() + "\n"


def main() -> None:
    from utpp.sim.config import json_schema

    print(render(json_schema()), end="")


if __name__ == "__main__":
    main()
