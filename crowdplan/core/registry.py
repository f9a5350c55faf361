"""The one registry mechanism: planners, replanners, trackers, crowd simulators, scenarios, maps.

A :class:`Registry` maps names to entries (a factory or a value, with an
optional config dataclass and a one-line summary). Built-in entries are
*declared* by module path and imported on first use, so asking for ``"astar"``
never imports OMPL. Third-party packages add entries through the ecosystem's
plugin convention, Python entry points, under the registry's group (for
example ``crowdplan.planners``); these are looked up only when a name is not
built in or when every name is listed.

Examples
--------
A package that ships a planner declares it in its ``pyproject.toml``::

    [project.entry-points."crowdplan.planners"]
    my-planner = "my_package.planner:MyPlanner"

and a script can register one directly:

>>> from crowdplan.core.registry import Registry
>>> shapes = Registry("shape", group=None)
>>> @shapes.register("square", summary="four equal sides")
... def make_square(side=1.0):
...     return [side] * 4
>>> shapes.make("square", side=2.0)
[2.0, 2.0, 2.0, 2.0]
>>> shapes.get("circle")
Traceback (most recent call last):
...
crowdplan.core.InvalidArgument: no shape named 'circle'; shapes: square
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from crowdplan.core.errors import CrowdplanError, InvalidArgument

__all__ = ["Entry", "Registry"]

T = TypeVar("T")


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered name.

    Parameters
    ----------
    name : str
        The name users pass.
    obj : object
        The factory (a class or function) or, for data registries, the value.
    config_type : type or None
        Frozen dataclass the factory takes as its one argument; None: it
        takes keyword arguments (or none).
    summary : str
        One line for listings.
    """

    name: str
    obj: T
    config_type: type | None = None
    summary: str = ""


class Registry(Generic[T]):
    """Names to entries, with lazy built-ins and entry-point plugins.

    Parameters
    ----------
    kind : str
        What is registered, singular (``"planner"``); used in messages.
    group : str or None
        Entry-point group searched for plugins; None: no plugins.
    error : type
        Exception raised for an unknown name (a :class:`CrowdplanError`).
    plural : str, optional
        Label of the name list in messages (default ``kind + "s"``).
    """

    def __init__(
        self,
        kind: str,
        group: str | None,
        error: type[CrowdplanError] = InvalidArgument,
        plural: str | None = None,
    ) -> None:
        self.kind = kind
        self.group = group
        self.error = error
        self.plural = plural or f"{kind}s"
        self._entries: dict[str, Entry[T]] = {}
        self._declared: dict[str, str] = {}  # name -> module whose import registers it
        self._modules: list[str] = []  # modules that register several names, imported on lookup
        self._plugins: dict[str, Any] | None = None  # name -> entry point, once scanned

    # ------------------------------------------------------------------ adding
    def register(
        self,
        name: str,
        obj: T | None = None,
        *,
        config_type: type | None = None,
        summary: str = "",
        replace: bool = False,
    ) -> Any:
        """Register ``obj`` under ``name``; without ``obj``, a decorator that does.

        ``replace=True`` lets a script register a name again (a notebook cell run
        twice); otherwise a second registration is an error.

        Raises
        ------
        ValueError
            If ``name`` is already registered (a programming error, not a user's).
        """

        def add(target: T) -> T:
            if not isinstance(name, str) or not name:
                raise InvalidArgument(f"{self.kind} name must be a non-empty string, got {name!r}")
            if name in self._entries and not replace:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            text = summary or (getattr(target, "__doc__", None) or "").strip()
            self._entries[name] = Entry(name, target, config_type, text)
            return target

        return add if obj is None else add(obj)

    def declare(self, name: str, module: str) -> None:
        """Say that importing ``module`` registers ``name`` (a lazy built-in)."""
        self._declared[name] = module

    def declare_module(self, module: str) -> None:
        """Say that importing ``module`` registers names of its own (at the first lookup)."""
        self._modules.append(module)

    def _import_modules(self) -> None:
        while self._modules:
            importlib.import_module(self._modules.pop(0))

    # ------------------------------------------------------------------ lookup
    def names(self) -> list[str]:
        """Every name: declared ones, then others registered, then plugins (none loaded)."""
        self._import_modules()
        out = list(self._declared)
        out += [n for n in self._entries if n not in self._declared]
        out += [n for n in self._plugin_points() if n not in out]
        return out

    def choices(self) -> _Choices:
        """A lazy container of :meth:`names` for ``argparse``'s ``choices``.

        Membership of a built-in name costs no plugin scan; listing does.
        """
        return _Choices(self)

    def __contains__(self, name: object) -> bool:
        self._import_modules()
        if name in self._entries or name in self._declared:
            return True
        return isinstance(name, str) and name in self._plugin_points()

    def get(self, name: str) -> Entry[T]:
        """The entry of ``name``, importing its module or plugin first if needed.

        Raises
        ------
        CrowdplanError
            ``self.error`` for an unknown name; the message lists the names.
        """
        self._import_modules()
        if name not in self._entries and name in self._declared:
            importlib.import_module(self._declared[name])
            if name not in self._entries:
                raise RuntimeError(f"module {self._declared[name]} did not register {name!r}")
        if name not in self._entries and isinstance(name, str):
            point = self._plugin_points().get(name)
            if point is not None:
                self._load_plugin(name, point)
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise self.error(
                f"no {self.kind} named {name!r}; {self.plural}: {', '.join(self.names())}"
            ) from None

    def entries(self) -> list[Entry[T]]:
        """Every entry, loading all declared modules and plugins (in :meth:`names` order)."""
        return [self.get(name) for name in self.names()]

    def make(self, name: str, /, *args: Any, **options: Any) -> Any:
        """Build ``name``: ``factory(config_type(**options))`` or ``factory(*args, **options)``.

        Raises
        ------
        InvalidArgument
            An option the config dataclass does not have (the message lists its options).
        """
        entry = self.get(name)
        if entry.config_type is None:
            return entry.obj(*args, **options)  # type: ignore[operator]
        return entry.obj(*args, self.config(name, **options))  # type: ignore[operator]

    def config(self, name: str, **options: Any) -> Any:
        """The config dataclass of ``name`` built from ``options``, checked by field name."""
        entry = self.get(name)
        if entry.config_type is None:
            if options:
                raise InvalidArgument(
                    f"{self.kind} {name!r} takes no options, got {sorted(options)}"
                )
            return None
        known = {f.name for f in dataclasses.fields(entry.config_type)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InvalidArgument(
                f"{self.kind} {name!r} has no option(s) {unknown}; its options are {sorted(known)}"
            )
        return entry.config_type(**options)

    # ------------------------------------------------------------------ plugins
    def _plugin_points(self) -> dict[str, Any]:
        if self._plugins is None:
            self._plugins = {}
            if self.group is not None:
                from importlib.metadata import entry_points

                for point in entry_points(group=self.group):
                    self._plugins.setdefault(point.name, point)
        return self._plugins

    def _load_plugin(self, name: str, point: Any) -> None:
        try:
            obj = point.load()
        except Exception as exc:  # a broken third-party package must not look like ours
            raise self.error(
                f"{self.kind} plugin {name!r} ({point.value}) failed to load: {exc}"
            ) from exc
        if name not in self._entries:  # the module did not register itself: the object is it
            self.register(name, obj, config_type=getattr(obj, "config_type", None))


class _Choices:
    """``argparse`` choices backed by a registry (see :meth:`Registry.choices`)."""

    def __init__(self, registry: Registry[Any]) -> None:
        self._registry = registry

    def __contains__(self, name: object) -> bool:
        return name in self._registry

    def __iter__(self) -> Iterator[str]:
        return iter(self._registry.names())

    def __len__(self) -> int:
        return len(self._registry.names())
