"""The documentation site's sources (``mkdocs.yml``, ``docs/api``, ``docs/tutorials``) and
the changelog, checked without building the site (``make docs`` builds it with ``--strict``).
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

import utpp

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"
TUTORIALS = ROOT / "docs" / "tutorials"
DIRECTIVE = re.compile(r"^::: ([\w.]+)\s*$", re.MULTILINE)


def _directives() -> set[str]:
    return {m for page in API.glob("*.md") for m in DIRECTIVE.findall(page.read_text("utf-8"))}


def test_every_public_name_has_an_api_entry_where_it_is_defined():
    documented = _directives()
    missing = []
    for name in utpp.__all__:
        if name == "__version__":
            continue
        module = utpp._EXPORTS[name]  # the module the name is imported from, or its package
        if not any(d.endswith("." + name) and d.startswith(module) for d in documented):
            missing.append(f"{name} ({module})")
    assert not missing, f"names of utpp.__all__ without a '::: module.Name' entry: {missing}"
    assert "__version__" in (API / "index.md").read_text("utf-8")


def test_every_api_entry_names_something_that_exists():
    for target in _directives():
        try:
            importlib.import_module(target)  # a module's page
            continue
        except ImportError:
            pass
        module, _, name = target.rpartition(".")
        found = importlib.import_module(module)
        assert hasattr(found, name), f"::: {target}: {module} has no {name}"


def test_api_pages_are_in_the_navigation():
    config = (ROOT / "mkdocs.yml").read_text("utf-8")
    for page in sorted(API.glob("*.md")):
        assert f"api/{page.name}" in config, f"docs/api/{page.name} is not in mkdocs.yml's nav"


def test_tutorials_are_stored_without_outputs_and_listed():
    config = (ROOT / "mkdocs.yml").read_text("utf-8")
    tutorials = sorted(TUTORIALS.glob("*.py"))
    assert len(tutorials) >= 4
    assert not list(TUTORIALS.glob("*.ipynb")), "tutorials are stored as percent-format .py"
    for path in tutorials:
        text = path.read_text("utf-8")
        assert text.count("# %%") >= 2 and "format_name" not in text, path.name
        assert f"tutorials/{path.name}" in config, f"{path.name} is not in mkdocs.yml's nav"
        assert "plt.show()" in text, f"{path.name} draws no figure"
        assert "/work/" not in text and "../shared" not in text, path.name


def _changelog_versions() -> list[str]:
    text = (ROOT / "CHANGELOG.md").read_text("utf-8")
    return re.findall(r"^## \[(\d+\.\d+\.\d+[^\]]*)\]", text, re.MULTILINE)


def test_changelog_top_version_is_the_package_version():
    with open(ROOT / "pyproject.toml", "rb") as f:
        version = tomllib.load(f)["project"]["version"]
    versions = _changelog_versions()
    assert versions, "CHANGELOG.md has no '## [X.Y.Z] - date' section"
    assert versions[0] == version, f"CHANGELOG.md's top version {versions[0]} != {version}"


@pytest.mark.parametrize("bad", ["0.0.9", "1.0.0"])
def test_changelog_check_can_fail(bad, monkeypatch, tmp_path):
    (tmp_path / "CHANGELOG.md").write_text(f"# Changelog\n\n## [{bad}] - 2026-01-01\n", "utf-8")
    (tmp_path / "pyproject.toml").write_bytes((ROOT / "pyproject.toml").read_bytes())
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    with pytest.raises(AssertionError, match="top version"):
        test_changelog_top_version_is_the_package_version()


def _keys(spec: dict) -> set[str]:
    """Every property name of a JSON schema, at any depth."""
    found: set[str] = set()
    if isinstance(spec, dict):
        for key, sub in spec.get("properties", {}).items():
            found.add(key)
            found |= _keys(sub)
        for sub in spec.get("anyOf", ()):
            found |= _keys(sub)
        if "items" in spec:
            found |= _keys(spec["items"])
    return found


def test_schema_page_names_every_section_and_key():
    from utpp.sim.config import json_schema

    spec = importlib.util.spec_from_file_location("schema_page", ROOT / "tools" / "schema_page.py")
    assert spec is not None and spec.loader is not None
    schema_page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(schema_page)
    schema = json_schema()
    page = schema_page.render(schema)
    for section in schema["properties"]:
        assert f"## [{section}]" in page, section
    keys = set().union(*(_keys(section) for section in schema["properties"].values()))
    missing = sorted(k for k in keys if f"| `{k}` |" not in page)
    assert not missing, f"keys of the schema missing from the page: {missing}"
    assert "| `radius` | number | `5.0` | 0.0 < x <= 1e7 |" in page  # a range, as the key declares
