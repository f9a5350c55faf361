"""Field rules declared once, with the field, for the frozen config dataclasses.

A config's simple rules (a finite number, ``> 0``, ``>= 0``, in ``[a, b]``, one
of some values, an integer ``>= 1``, ``None`` allowed...) are declared with the
field itself: each helper below returns a :func:`dataclasses.field` with the
default and the rule in its metadata. ``validate(self)`` in ``__post_init__``
checks every rule in field order and raises :class:`crowdplan.core.InvalidArgument`
naming the class, the field and the value; the rules that tie several fields
together stay short explicit code after it. The experiment-file parser reads
the same declarations (:func:`problem`), so a file is refused for the reason a
Python caller is.

A small helper rather than a validation library (pydantic, attrs, msgspec): the
configs stay plain frozen :mod:`dataclasses` that users build by keyword and that
hold numpy arrays, with no dependency and nothing measurable added to the
start-up of ``crowdplan plan``, and the messages stay crowdplan's own errors.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Limits:
...     v_max: float = positive(0.55, unit="m/s")
...     mode: str = one_of("fast", "slow", default="fast")
...     cap: int | None = integer(None, ge=1, none=True)
...
...     def __post_init__(self) -> None:
...         validate(self)
>>> Limits(cap=3).cap
3
>>> Limits(v_max=-1.0)
Traceback (most recent call last):
...
crowdplan.core.InvalidArgument: Limits.v_max must be > 0 m/s, got -1.0
>>> problem(Limits, "mode", "slow!")
"must be 'fast' or 'slow', got 'slow!'"

A subclass that re-declares a field only to change its default keeps the base
class's rule; to change the rule, declare another.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import typing
from collections.abc import Mapping
from dataclasses import MISSING
from typing import Any, NamedTuple

from crowdplan.core.errors import InvalidArgument, shown

__all__ = [
    "Rule",
    "fraction",
    "integer",
    "nonnegative",
    "one_of",
    "positive",
    "problem",
    "real",
    "rules",
    "validate",
]

_KEY = "crowdplan.rule"


def _number(x: float) -> str:
    if x == math.pi:
        return "pi"
    if x == 2 * math.pi:
        return "2 pi"
    return f"{x:g}"


class Rule(NamedTuple):  # not a dataclass: made at import, a named tuple costs far less
    """What a field accepts: a real number or an integer within bounds, or one of some values.

    Build rules with :func:`real`, :func:`positive`, :func:`nonnegative`,
    :func:`fraction`, :func:`integer` and :func:`one_of`, which also make the field.
    Booleans are never numbers here; ``NaN`` never passes a numeric rule.
    """

    kind: str  # "real", "int" or "choice"
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    none: bool = False  # None is accepted too
    finite: bool = True  # "real": +-inf refused (bounds apply as well)
    choices: tuple[Any, ...] = ()
    unit: str = ""
    note: str = ""

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` satisfies the rule.

        >>> positive().metadata[_KEY].accepts(True)
        False
        """
        if value is None:
            return self.none
        if self.kind == "choice":
            try:
                return bool(value in self.choices)
            except (TypeError, ValueError):  # an array compared with a string...
                return False
        if isinstance(value, bool) or not isinstance(
            value, numbers.Integral if self.kind == "int" else numbers.Real
        ):
            return False
        if value != value or (self.finite and not math.isfinite(value)):
            return False
        return (
            (self.gt is None or value > self.gt)
            and (self.ge is None or value >= self.ge)
            and (self.lt is None or value < self.lt)
            and (self.le is None or value <= self.le)
        )

    @property
    def text(self) -> str:
        """What the field must be, as the messages say it: ``"> 0 s or None"``."""
        if self.kind == "choice":
            words = [repr(c) for c in self.choices] + (["None"] if self.none else [])
            listed = words[0] if len(words) == 1 else f"{', '.join(words[:-1])} or {words[-1]}"
            return listed if len(words) <= 2 else f"one of {listed}"
        low = (self.gt, "(", ">") if self.gt is not None else (self.ge, "[", ">=")
        high = (self.lt, ")", "<") if self.lt is not None else (self.le, "]", "<=")
        if low[0] is not None and high[0] is not None:
            bound = f"in {low[1]}{_number(low[0])}, {_number(high[0])}{high[1]}"
        elif low[0] is not None:
            bound = f"{low[2]} {_number(low[0])}"
        elif high[0] is not None:
            bound = f"{high[2]} {_number(high[0])}"
        else:
            bound = ""
        if self.kind == "int":
            text = f"an integer {bound}".rstrip()
        else:
            text = bound or ("a finite number" if self.finite else "a number")
        text += f" {self.unit}" if self.unit and bound else ""
        text += f" ({self.note})" if self.note else ""
        return text + (" or None" if self.none else "")

    def reason(self, value: Any) -> str:
        """``"must be <text>, got <value>"``, the message's end.

        >>> positive().metadata[_KEY].reason(float("inf"))
        'must be finite and > 0, got inf'
        """
        text = self.text
        infinite = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if infinite and self.kind == "real" and self.finite and math.isinf(value):
            text = text if text.startswith("a finite") else f"finite and {text}"
        return f"must be {text}, got {shown(value)}"


def _field(rule: Rule, default: Any) -> Any:
    return dataclasses.field(default=default, metadata={_KEY: rule})


def real(
    default: Any = MISSING,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    none: bool = False,
    finite: bool = True,
    unit: str = "",
    note: str = "",
) -> Any:
    """A real-number field (finite unless ``finite=False``) within the given bounds.

    ``gt``/``ge`` and ``lt``/``le`` are exclusive/inclusive bounds; ``none``
    accepts ``None`` too; ``unit`` and ``note`` go into the message
    (``"must be > 0 s (inf: no limit), got -1"``).
    """
    return _field(Rule("real", gt, ge, lt, le, none, finite, (), unit, note), default)


def positive(default: Any = MISSING, **kw: Any) -> Any:
    """A real-number field ``> 0`` (see :func:`real` for the keywords)."""
    return real(default, gt=0.0, **kw)


def nonnegative(default: Any = MISSING, **kw: Any) -> Any:
    """A real-number field ``>= 0`` (see :func:`real` for the keywords)."""
    return real(default, ge=0.0, **kw)


def fraction(default: Any = MISSING, **kw: Any) -> Any:
    """A real-number field in ``[0, 1]`` (see :func:`real` for the keywords)."""
    return real(default, ge=0.0, le=1.0, **kw)


def integer(
    default: Any = MISSING,
    *,
    ge: int | None = None,
    le: int | None = None,
    none: bool = False,
) -> Any:
    """An integer field (``int`` or numpy integer, never ``bool``) in ``[ge, le]``."""
    return _field(Rule("int", ge=ge, le=le, none=none), default)


def one_of(*choices: Any, default: Any = MISSING, none: bool = False) -> Any:
    """A field that is one of ``choices`` (or of a ``typing.Literal`` given alone)."""
    if len(choices) == 1 and typing.get_origin(choices[0]) is typing.Literal:
        choices = typing.get_args(choices[0])
    return _field(Rule("choice", none=none, choices=tuple(choices)), default)


_RULES: dict[type, dict[str, Rule]] = {}


def rules(cls: type) -> Mapping[str, Rule]:
    """The declared rule of each field of dataclass ``cls`` that has one, in field order.

    A field re-declared by a subclass without a rule keeps its base class's.
    """
    found = _RULES.get(cls)
    if found is None:
        found = {}
        for f in dataclasses.fields(cls):
            for klass in cls.__mro__:
                own = klass.__dict__.get("__dataclass_fields__", {}).get(f.name)
                if own is not None and _KEY in own.metadata:
                    found[f.name] = own.metadata[_KEY]
                    break
        _RULES[cls] = found
    return found


def validate(obj: Any, like: type | None = None) -> None:
    """Check every declared rule of dataclass instance ``obj``, in field order.

    ``like`` takes the rules, and the class named in the message, from
    another class with fields of the same names (a part of a larger config
    keeps the larger one's rules and messages).

    Raises
    ------
    InvalidArgument
        For the first field that breaks its rule: ``"<Class>.<field> must be
        <rule>, got <value>"``.
    """
    owner = type(obj) if like is None else like
    table = rules(owner)
    names = table if like is None else [f.name for f in dataclasses.fields(obj)]
    for name in names:
        rule = table.get(name)
        if rule is None:
            continue
        value = getattr(obj, name)
        if not rule.accepts(value):
            raise InvalidArgument(f"{owner.__name__}.{name} {rule.reason(value)}")


_SIMPLE = {"float": (int, float), "int": (int,), "bool": (bool,), "str": (str,)}


def problem(cls: type, name: str, value: Any) -> str | None:
    """Why ``value`` cannot be field ``name`` of dataclass ``cls``, or None if it can.

    The field's rule decides when it has one; otherwise its annotation, when it
    is made of ``float``, ``int``, ``bool``, ``str`` and ``None`` (other
    annotations accept anything: the class checks those values itself). For
    reading files, whose values arrive untyped.

    >>> @dataclasses.dataclass(frozen=True)
    ... class C:
    ...     flag: bool = False
    >>> problem(C, "flag", "yes")
    "must be bool, got 'yes'"
    """
    rule = rules(cls).get(name)
    if rule is not None:
        return None if rule.accepts(value) else rule.reason(value)
    annotation = {f.name: f.type for f in dataclasses.fields(cls)}[name]
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    parts = [p.strip() for p in text.split("|")]
    if value is None and "None" in parts:
        return None
    allowed = [t for p in parts for t in _SIMPLE.get(p, ())]
    if not allowed:
        return None
    ok = isinstance(value, tuple(allowed)) and not (
        isinstance(value, bool) and "bool" not in parts  # True is an int, never a number here
    )
    return None if ok else f"must be {text}, got {shown(value)}"
