"""Resolve cross-references to crowdplan's public re-exports to where the object is documented.

The API pages document each object once, in the module that defines it
(``crowdplan.tracking.wheelchair.WheelchairMPC``), while docstrings and guides name it
by its public path (``crowdplan.tracking.WheelchairMPC``). When Sphinx finds no target
for a ``crowdplan.`` reference, this handler imports the named object and retries with
its defining module and qualified name, so links survive modules moving inside a
package (a module becoming a package re-exports the same names).
"""

from __future__ import annotations

import importlib
import types
from typing import Any

PACKAGE = "crowdplan"


def _lookup(target: str) -> Any:
    """The object a dotted ``target`` names, or None."""
    parts = target.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for name in parts[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            return None
        return obj
    return None


def canonical_name(target: str) -> str | None:
    """Where ``target`` is defined (``module.qualname``), if that differs from ``target``."""
    if target != PACKAGE and not target.startswith(PACKAGE + "."):
        return None
    obj = _lookup(target)
    if obj is None:
        return None
    if isinstance(obj, types.ModuleType):
        real = obj.__name__
    else:
        module = getattr(obj, "__module__", None)
        qualname = getattr(obj, "__qualname__", None)
        if not isinstance(module, str) or not isinstance(qualname, str):
            return None
        real = f"{module}.{qualname}"
    return real if real != target else None


def resolve(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    real = canonical_name(node.get("reftarget", ""))
    if real is None:
        return None
    retry = node.deepcopy()
    retry["reftarget"] = real
    domain = env.get_domain("py")
    return domain.resolve_xref(
        env, node["refdoc"], app.builder, node["reftype"], real, retry, contnode
    )


def setup(app):
    app.connect("missing-reference", resolve)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
