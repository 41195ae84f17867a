"""Names of a package loaded on first use (PEP 562), so that importing the package stays cheap.

A package lists its public names with the module that defines each and ends with::

    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

This module imports nothing but the standard library.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package with lazy names.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : Mapping[str, str]
        Public name -> the module that defines it.

    Returns
    -------
    tuple
        ``__getattr__(name)``, which imports ``name`` from its module on first use and keeps
        it as a plain attribute of the package (an unknown name raises ``AttributeError``),
        and ``__dir__()``, the package's attributes with the names not yet loaded.
    """

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)  # the next lookup is a plain attribute
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *exports})

    return __getattr__, __dir__
