"""mkdocs hooks of the documentation site (``hooks:`` in ``mkdocs.yml``).

Three pages are made while the site builds, never stored: the home page, from ``README.md``
(its links into ``docs/`` made relative to the site), ``changelog.md`` from ``CHANGELOG.md``,
and ``reference/schema.md``, the experiment-file reference rendered from
:func:`utpp.sim.config.json_schema` by ``tools/schema_page.py``. Links from the pages in
``docs/`` to ``../README.md`` point at the home page.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
_README_LINK = re.compile(r"\]\(\.\./README\.md")
_DOCS_LINK = re.compile(r"\]\(docs/")
_CHANGELOG_LINK = re.compile(r"\]\(CHANGELOG\.md")


def _schema_page() -> str:
    spec = importlib.util.spec_from_file_location("schema_page", ROOT / "tools" / "schema_page.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from utpp.sim.config import json_schema

    page: str = module.render(json_schema())
    return page


def on_files(files: Files, config: Any) -> Files:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    home = _CHANGELOG_LINK.sub("](changelog.md", _DOCS_LINK.sub("](", readme))
    files.append(File.generated(config, "index.md", content=home))
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    files.append(File.generated(config, "changelog.md", content=changelog))
    files.append(File.generated(config, "reference/schema.md", content=_schema_page()))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    if page.file.src_uri == "index.md":
        return markdown
    depth = page.file.src_uri.count("/")
    return _README_LINK.sub("](" + "../" * depth + "index.md", markdown)
