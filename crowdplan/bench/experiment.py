"""Experiment files for planner-comparison campaigns: schema, validation, expansion into runs.

A campaign file (TOML or YAML) names maps with their queries (``[[maps]]``),
planners with their settings (``[[planners]]``: a crowdplan planner, or
``ompl:<Class>`` for an unmodified OMPL planner), crowd scenarios
(``[[crowds]]``), cost weights (``crowd_weights``), budgets (``[[budgets]]``) and a
repetition count; with ``kind = "closed_loop"`` every run is one episode of
:func:`crowdplan.sim.simulate` instead of one planning query (with a
``[navigator]`` section and a ``tracker`` per planner).
:func:`load_experiment` reads and checks *everything* before any run starts
(unknown planner or option, missing map, a field of the wrong type, an occupied
start...), raising :class:`ExperimentError` that names the file, the field and
the reason.  :meth:`Campaign.runs` expands the grid into :class:`RunSpec`
records: one **experiment** (one OMPL log) is a map, query, crowd scenario,
weight and budget, and inside it every planner runs ``repetitions`` times, run
``r`` seeded with ``seed + r``.

Every key with its default and meaning, the closed-loop differences and when a
closed-loop campaign is reproducible: ``docs/design/experiment-files.md``;
files that run: ``examples/*.toml``.

Examples
--------
>>> import textwrap
>>> text = textwrap.dedent('''
...     name = "tiny"
...     [[maps]]
...     map = "station"
...     queries = [{start = [20.0, 1.5], goal = [27.5, 23.8]}]
...     [[planners]]
...     planner = "astar"
...     [[budgets]]
...     time_limit = 2.0
... ''')
>>> campaign = parse_experiment(text, "tiny.toml")
>>> [e.name for e in campaign.experiments()]
['station-q0-nocrowd-w0-t2']
>>> len(campaign.runs())
1
>>> parse_experiment(text.replace('"astar"', '"astra"'), "tiny.toml")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
crowdplan.bench.experiment.ExperimentError: tiny.toml: planners[0].planner: no planner named ...
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from crowdplan.core import CrowdplanError
from crowdplan.core.fields import problem
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.robots.geometry import ONE_SHOT_PLANNING_RADIUS, RobotGeometry

__all__ = [
    "Budget",
    "Campaign",
    "CrowdSpec",
    "ExperimentError",
    "ExperimentSpec",
    "MapSpec",
    "PlannerSpec",
    "Query",
    "RunSpec",
    "load_experiment",
    "parse_experiment",
]

OMPL_PREFIX = "ompl:"
# OMPL planners whose helper threads call the (Python) validity checker while
# the solving thread holds the GIL: they can hang in the ompl 2.0.1 bindings.
_OMPL_UNSAFE = {"PRM": "its roadmap thread", "PRMstar": "its roadmap thread"}
_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


class ExperimentError(CrowdplanError, ValueError):
    """An experiment file is invalid; names the file, the field and the reason.

    Examples
    --------
    >>> err = ExperimentError("c.toml", "budgets[0].time_limit", "must be > 0, got -1")
    >>> str(err), err.exit_code
    ('c.toml: budgets[0].time_limit: must be > 0, got -1', 17)
    """

    exit_code = 17

    def __init__(self, file: str, field: str, reason: str) -> None:
        super().__init__(f"{file}: {field}: {reason}")
        self.file, self.field, self.reason = file, field, reason


# ------------------------------------------------------------------ values
@dataclass(frozen=True)
class Query:
    """A start and goal ``(x, y)`` in the map frame, metres.

    Queries read from a MovingAI ``.scen`` file carry the file's optimal
    length (octile moves on 1 m cells, no corner cutting) and bucket.
    """

    start: tuple[float, float]
    goal: tuple[float, float]
    optimal_length: float | None = None
    bucket: int | None = None


@dataclass(frozen=True)
class MapSpec:
    """A map (``map`` is a bundled name or an absolute path) and its queries."""

    label: str
    map: str
    queries: tuple[Query, ...]


@dataclass(frozen=True)
class PlannerSpec:
    """A planner configuration: crowdplan registry name or ``ompl:<Class>``."""

    label: str
    planner: str
    options: tuple[tuple[str, Any], ...] = ()
    max_iterations: int | None = None  # None: the budget's; 0: no cap
    tracker: str | None = None  # closed loop only: "mpc" or "pure_pursuit"

    @property
    def is_ompl(self) -> bool:
        """Whether this is an unmodified OMPL planner run by ``ompl.tools.Benchmark``."""
        return self.planner.startswith(OMPL_PREFIX)

    @property
    def log_name(self) -> str:
        """Name in the OMPL log: OMPL's own ``geometric_<Class>``, else ``crowdplan_<label>``."""
        if self.is_ompl:
            return "geometric_" + self.planner[len(OMPL_PREFIX) :]
        return "crowdplan_" + self.label


@dataclass(frozen=True)
class CrowdSpec:
    """The crowd of an experiment (``scenario="none"``: no crowd).

    Planning campaigns turn it into a crowd-density layer
    (``random_destinations`` simulated for ``seconds``, or a ``density``
    file). Closed-loop campaigns play ``scenario`` (any
    :func:`crowdplan.humans.scenario_names` name that plays on a map) with
    ``people`` people moved by ``simulator``, seeded by each run's seed.
    """

    label: str
    scenario: str = "none"
    people: int = 60
    seconds: float = 40.0
    seed: int = 0
    density: str | None = None  # absolute path of a .npy for scenario "density"
    simulator: str | None = None  # closed loop: "orca" or "social_force"
    people_see_robot: bool | None = None  # closed loop: None = the scenario's default


@dataclass(frozen=True)
class Budget:
    """Cap and optional iteration budget of every run.

    For planning runs ``time_limit`` is wall-clock seconds of the planner;
    for closed-loop runs it is *simulated* seconds of the episode, and
    ``planner_time_limit`` the wall-clock budget of each planning call.
    """

    time_limit: float
    max_iterations: int | None = None
    planner_time_limit: float | None = None

    @property
    def label(self) -> str:
        """Short token for experiment names, e.g. ``t1-i2000`` or ``t40-p0.5``."""
        text = f"t{self.time_limit:g}"
        text += f"-i{self.max_iterations}" if self.max_iterations else ""
        return text + (f"-p{self.planner_time_limit:g}" if self.planner_time_limit else "")


@dataclass(frozen=True)
class ExperimentSpec:
    """One problem of the grid: what one OMPL log describes."""

    name: str
    map_label: str
    map: str
    query_index: int
    query: Query
    crowd: CrowdSpec
    crowd_weight: float
    budget: Budget


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs; JSON-able, hashed into :attr:`key` for resume.

    ``kind`` is ``"plan"`` (one planning query) or ``"closed_loop"`` (one
    closed-loop episode of :func:`crowdplan.sim.simulate`, whose navigator
    takes the ``navigator`` fields). Optional fields that are None are left
    out of :meth:`to_dict`, so the keys of planning runs do not depend on the
    fields closed-loop runs added.
    """

    kind: Literal["plan", "closed_loop"]
    campaign: str
    experiment: ExperimentSpec
    planner: PlannerSpec
    repetition: int
    seed: int
    robot_radius: float
    unknown: Literal["occupied", "free"]
    navigator: tuple[tuple[str, Any], ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (tuples become lists; unset optional fields left out)."""
        return _strip_unset(json.loads(json.dumps(dataclasses.asdict(self))))

    @property
    def key(self) -> str:
        """Stable hash of the spec: the same run in a resumed campaign has the same key."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    @property
    def max_iterations(self) -> int | None:
        """The iteration budget of this run (planner override, else the budget's)."""
        override = self.planner.max_iterations
        if override is None:
            return self.experiment.budget.max_iterations
        return override or None


@dataclass(frozen=True)
class Campaign:
    """A validated experiment file."""

    name: str
    source: str
    seed: int
    repetitions: int
    robot_radius: float
    unknown: Literal["occupied", "free"]
    maps: tuple[MapSpec, ...]
    planners: tuple[PlannerSpec, ...]
    crowds: tuple[CrowdSpec, ...]
    crowd_weights: tuple[float, ...]
    budgets: tuple[Budget, ...]
    kind: Literal["plan", "closed_loop"] = "plan"
    navigator: tuple[tuple[str, Any], ...] = ()
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def experiments(self) -> list[ExperimentSpec]:
        """The grid of problems, in file order."""
        out = []
        closed = self.kind == "closed_loop"
        for m in self.maps:
            for qi, query in enumerate(m.queries):
                for crowd in self.crowds:
                    weights = (0.0,) if crowd.scenario == "none" or closed else self.crowd_weights
                    for weight in weights:
                        for budget in self.budgets:
                            w = "" if closed else f"-w{weight:g}"
                            name = f"{m.label}-q{qi}-{crowd.label}{w}-{budget.label}"
                            out.append(
                                ExperimentSpec(
                                    name, m.label, m.map, qi, query, crowd, weight, budget
                                )
                            )
        return out

    def runs(self) -> list[RunSpec]:
        """Every run: experiments x planners x repetitions; run ``r`` has seed ``seed + r``."""
        navigator = self.navigator if self.kind == "closed_loop" else None
        return [
            RunSpec(
                self.kind,
                self.name,
                exp,
                planner,
                r,
                self.seed + r,
                self.robot_radius,
                self.unknown,
                navigator,
            )
            for exp in self.experiments()
            for planner in self.planners
            for r in range(self.repetitions)
        ]


# ----------------------------------------------------------------- parsing
def load_experiment(path: str | Path) -> Campaign:
    """Read and validate an experiment file (``.toml``, ``.yaml`` or ``.yml``).

    Relative map and density paths are resolved against the file's directory.

    Raises
    ------
    ExperimentError
        For a missing or unreadable file, a syntax error, or any invalid field.
    """
    path = Path(path)
    shown = str(path)
    if path.suffix.lower() not in (".toml", ".yaml", ".yml"):
        raise ExperimentError(shown, "(file)", "expected a .toml, .yaml or .yml experiment file")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ExperimentError(shown, "(file)", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ExperimentError(shown, "(file)", f"cannot read it: {exc}") from None
    fmt = "toml" if path.suffix.lower() == ".toml" else "yaml"
    return parse_experiment(text, shown, fmt=fmt, base_dir=path.resolve().parent)


def parse_experiment(
    text: str, source: str = "<string>", fmt: str = "toml", base_dir: Path | None = None
) -> Campaign:
    """Validate experiment ``text`` (``fmt`` "toml" or "yaml"): docs/design/experiment-files.md."""
    try:
        raw = tomllib.loads(text) if fmt == "toml" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        reason = str(exc).replace("\n", " ")
        raise ExperimentError(source, "(syntax)", f"not valid {fmt.upper()}: {reason}") from None
    if not isinstance(raw, dict):
        raise ExperimentError(source, "(top level)", "must be a table of fields")
    return _Parser(source, base_dir or Path.cwd()).campaign(raw)


_TOP_KEYS = {
    "name",
    "seed",
    "repetitions",
    "robot_radius",
    "unknown",
    "crowd_weights",
    "maps",
    "planners",
    "crowds",
    "budgets",
    "description",
    "kind",
    "navigator",
}
_KINDS = ("plan", "closed_loop")
# NavigatorConfig fields a closed-loop campaign sets elsewhere
_NAVIGATOR_OWN = {
    "robot_radius": "the campaign's robot_radius",
    "seed": "each run's seed (seed + repetition)",
    "planner_time_limit": "budgets[].planner_time_limit",
    "planner_max_iterations": "budgets[].max_iterations or planners[].max_iterations",
    "unknown": "the campaign's unknown",
}


class _Parser:
    """Field-by-field checks; every error names ``source`` and the field path."""

    def __init__(self, source: str, base_dir: Path) -> None:
        self.source, self.base_dir = source, base_dir
        self.kind = "plan"

    def fail(self, where: str, reason: str) -> ExperimentError:
        return ExperimentError(self.source, where, reason)

    # -- typed getters
    def get(self, table: Mapping, key: str, where: str, kind: str, default: Any = ...) -> Any:
        if key not in table:
            if default is ...:
                raise self.fail(f"{where}{key}", "required field is missing")
            return default
        return self.check(table[key], f"{where}{key}", kind)

    def check(self, value: Any, where: str, kind: str) -> Any:
        ok = {
            "str": isinstance(value, str),
            "int": isinstance(value, int) and not isinstance(value, bool),
            "float": isinstance(value, int | float)
            and not isinstance(value, bool)
            and math.isfinite(value),
            "bool": isinstance(value, bool),
            "list": isinstance(value, list),
            "table": isinstance(value, dict),
        }[kind]
        if not ok:
            names = {
                "float": "a finite number",
                "int": "an integer",
                "str": "a string",
                "bool": "true or false",
                "list": "a list",
                "table": "a table",
            }
            raise self.fail(where, f"must be {names[kind]}, got {value!r}")
        return float(value) if kind == "float" else value

    def no_extra(self, table: Mapping, allowed: set[str], where: str) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            raise self.fail(
                f"{where}{extra[0]}", f"unknown field; allowed: {', '.join(sorted(allowed))}"
            )

    def tables(self, raw: Mapping, key: str, required: bool) -> list[tuple[str, dict]]:
        items = self.get(raw, key, "", "list", None if not required else ...)
        if items is None:
            return []
        if required and not items:
            raise self.fail(key, "needs at least one entry")
        return [
            (f"{key}[{i}].", self.check(t, f"{key}[{i}]", "table")) for i, t in enumerate(items)
        ]

    # -- sections
    def campaign(self, raw: Mapping) -> Campaign:
        self.no_extra(raw, _TOP_KEYS, "")
        name = self.get(raw, "name", "", "str")
        if not _NAME_RE.match(name):
            raise self.fail("name", f"use letters, digits, '_', '.' or '-' only, got {name!r}")
        kind = self.get(raw, "kind", "", "str", "plan")
        if kind not in _KINDS:
            raise self.fail("kind", f"must be 'plan' or 'closed_loop', got {kind!r}")
        self.kind = kind
        closed = kind == "closed_loop"
        seed = self.get(raw, "seed", "", "int", 0)
        reps = self.get(raw, "repetitions", "", "int", 1)
        if reps < 1:
            raise self.fail("repetitions", f"must be >= 1, got {reps}")
        # closed loop: the chair's planning radius (RobotGeometry's default)
        body = RobotGeometry().body_radius
        default = RobotGeometry().planning_radius if closed else ONE_SHOT_PLANNING_RADIUS
        radius = self.get(raw, "robot_radius", "", "float", default)
        if radius < 0:
            raise self.fail("robot_radius", f"must be >= 0 metres, got {radius:g}")
        if closed and radius < body:
            raise self.fail(
                "robot_radius",
                f"is the planning radius of the simulated chair, at least its body's {body:g} m; "
                f"got {radius:g}",
            )
        unknown = self.get(raw, "unknown", "", "str", "occupied")
        if unknown not in ("occupied", "free"):
            raise self.fail("unknown", f"must be 'occupied' or 'free', got {unknown!r}")
        if closed and "crowd_weights" in raw:
            raise self.fail(
                "crowd_weights",
                "closed-loop campaigns take no crowd weights: set the navigator's "
                "proxemic_weight / crowd_weight in [navigator]",
            )
        if not closed and "navigator" in raw:
            raise self.fail(
                "navigator", "only closed-loop campaigns (kind = 'closed_loop') have one"
            )
        weights = tuple(
            self.check(w, f"crowd_weights[{i}]", "float")
            for i, w in enumerate(self.get(raw, "crowd_weights", "", "list", [5.0]))
        )
        if not weights or any(w < 0 for w in weights):
            raise self.fail("crowd_weights", f"needs one or more weights >= 0, got {list(weights)}")
        navigator = self.navigator(self.get(raw, "navigator", "", "table", {})) if closed else ()
        planners = tuple(
            self.planner(w, t, i) for i, (w, t) in enumerate(self.tables(raw, "planners", True))
        )
        if closed:
            self.navigator_loops(navigator, planners)
        self.unique([p.label for p in planners], "planners", "label")
        crowds = tuple(
            self.crowd(w, t, i, seed) for i, (w, t) in enumerate(self.tables(raw, "crowds", False))
        )
        crowds = crowds or (CrowdSpec("nocrowd"),)
        self.unique([c.label for c in crowds], "crowds", "label")
        budgets = tuple(self.budget(w, t) for w, t in self.tables(raw, "budgets", True))
        maps = tuple(self.map(w, t, radius, unknown) for w, t in self.tables(raw, "maps", True))
        self.unique([m.label for m in maps], "maps", "label")
        return Campaign(
            name=name,
            source=self.source,
            seed=seed,
            repetitions=reps,
            robot_radius=radius,
            unknown=unknown,
            maps=maps,
            planners=planners,
            crowds=crowds,
            crowd_weights=weights,
            budgets=budgets,
            kind=kind,
            navigator=navigator,
            raw=raw,
        )

    def navigator(self, table: dict) -> tuple[tuple[str, Any], ...]:
        """``[navigator]``: fields of :class:`crowdplan.navigation.NavigatorConfig`, each
        checked by its declaration (:func:`crowdplan.core.fields.problem`)."""
        from crowdplan.navigation import NavigatorConfig

        known = {f.name for f in dataclasses.fields(NavigatorConfig)}
        for key in sorted(table):
            if key in _NAVIGATOR_OWN:
                raise self.fail(f"navigator.{key}", f"is set by {_NAVIGATOR_OWN[key]}")
            if key not in known:
                allowed = ", ".join(sorted(known - set(_NAVIGATOR_OWN)))
                raise self.fail(f"navigator.{key}", f"unknown field; allowed: {allowed}")
            reason = problem(NavigatorConfig, key, table[key])
            if reason is not None:
                raise self.fail(f"navigator.{key}", reason)
        try:  # the rules that tie fields together
            NavigatorConfig(**table)
        except (CrowdplanError, ValueError, TypeError) as exc:
            raise self.fail("navigator", str(exc)) from None
        return tuple(sorted(table.items()))

    def navigator_loops(
        self, navigator: tuple[tuple[str, Any], ...], planners: tuple[PlannerSpec, ...]
    ) -> None:
        """Every ``[navigator]`` field and iteration cap must apply to each planner's loop
        (:meth:`crowdplan.navigation.NavigatorConfig.check_loop`)."""
        from crowdplan.navigation import NavigatorConfig, replanner_names

        config = NavigatorConfig(**dict(navigator))
        for i, spec in enumerate(planners):
            loop = "replanner" if spec.planner in replanner_names() else "planner"
            if loop == "replanner" and spec.max_iterations:
                raise self.fail(
                    f"planners[{i}].max_iterations",
                    f"the replanner {spec.planner!r} makes no planning calls to cap",
                )
            bad = config.inapplicable(loop)
            if bad:
                other = "a replanner" if loop == "planner" else "a planner"
                raise self.fail(
                    f"navigator.{next(iter(bad))}",
                    f"applies only to {other}, not to planners[{i}] {spec.planner!r} "
                    f"(a {loop}): give it a campaign of its own",
                )

    def unique(self, labels: list[str], key: str, what: str) -> None:
        for i, label in enumerate(labels):
            if label in labels[:i]:
                raise self.fail(
                    f"{key}[{i}].{what}", f"{label!r} is used twice; give each entry its own {what}"
                )

    def label(self, table: Mapping, where: str, default: str) -> str:
        label = self.get(table, "label", where, "str", default)
        if not _NAME_RE.match(label):
            raise self.fail(f"{where}label", f"use letters, digits, '_', '.' or '-', got {label!r}")
        return label

    def planner(self, where: str, table: dict, index: int) -> PlannerSpec:
        closed = self.kind == "closed_loop"
        allowed = {"planner", "label", "options", "max_iterations"} | (
            {"tracker"} if closed else set()
        )
        self.no_extra(table, allowed, where)
        name = self.get(table, "planner", where, "str")
        if closed and name.startswith(OMPL_PREFIX):
            raise self.fail(
                f"{where}planner",
                f"{name!r}: unmodified OMPL planners run only in planning campaigns; the closed "
                "loop needs a crowdplan planner (crowdplan's rrtstar etc. wrap OMPL's)",
            )
        label = self.label(table, where, name.replace(OMPL_PREFIX, "ompl-"))
        options = self.get(table, "options", where, "table", {})
        max_it = self.get(table, "max_iterations", where, "int", None)
        if max_it is not None and max_it < 0:
            raise self.fail(f"{where}max_iterations", f"must be >= 0 (0 = no cap), got {max_it}")
        tracker = None
        if closed:
            from crowdplan.sim.runner import tracker_names

            tracker = self.get(table, "tracker", where, "str", "mpc")
            if tracker not in tracker_names():
                raise self.fail(
                    f"{where}tracker",
                    f"no tracker named {tracker!r}; trackers: {', '.join(tracker_names())}",
                )
        spec = PlannerSpec(label, name, tuple(sorted(options.items())), max_it, tracker)
        try:
            check_planner(spec)
        except (CrowdplanError, ValueError, TypeError) as exc:
            field_ = "planner" if getattr(exc, "bad_name", False) else "options"
            raise self.fail(f"{where}{field_}", str(exc)) from None
        return spec

    def crowd(self, where: str, table: dict, index: int, seed: int) -> CrowdSpec:
        if self.kind == "closed_loop":
            return self.closed_loop_crowd(where, table, index)
        allowed = {"label", "scenario", "people", "seconds", "seed", "density"}
        self.no_extra(table, allowed, where)
        scenario = self.get(table, "scenario", where, "str", "random_destinations")
        if scenario not in ("none", "random_destinations", "density"):
            raise self.fail(
                f"{where}scenario",
                f"must be 'none', 'random_destinations' or 'density', got {scenario!r}",
            )
        default_label = {"none": "nocrowd", "density": "density"}.get(scenario, "crowd")
        label = self.label(table, where, default_label if index == 0 else f"{default_label}{index}")
        people = self.get(table, "people", where, "int", 60)
        seconds = self.get(table, "seconds", where, "float", 40.0)
        crowd_seed = self.get(table, "seed", where, "int", seed)
        if people < 1:
            raise self.fail(f"{where}people", f"must be >= 1, got {people}")
        if seconds <= 0:
            raise self.fail(f"{where}seconds", f"must be > 0, got {seconds:g}")
        density = None
        if scenario == "density":
            rel = self.get(table, "density", where, "str")
            path = (self.base_dir / rel).resolve()
            if not path.is_file():
                raise self.fail(f"{where}density", f"file {rel!r} not found (looked at {path})")
            density = str(path)
        return CrowdSpec(label, scenario, people, seconds, crowd_seed, density)  # type: ignore[arg-type]

    def closed_loop_crowd(self, where: str, table: dict, index: int) -> CrowdSpec:
        from crowdplan.humans.scenarios import scenario_brings_map, scenario_names

        self.no_extra(
            table, {"label", "scenario", "people", "simulator", "people_see_robot"}, where
        )
        scenario = self.get(table, "scenario", where, "str", "random_destinations")
        names = [n for n in scenario_names() if not scenario_brings_map(n)]
        if scenario in scenario_names() and scenario not in names:
            raise self.fail(
                f"{where}scenario",
                f"{scenario!r} brings its own map; a campaign's experiments "
                f"play on their [[maps]] (use one of: none, {', '.join(names)})",
            )
        if scenario not in ("none", *names):
            raise self.fail(
                f"{where}scenario", f"no crowd scenario {scenario!r}; use none, {', '.join(names)}"
            )
        default_label = "nocrowd" if scenario == "none" else scenario
        label = self.label(table, where, default_label if index == 0 else f"{default_label}{index}")
        people = self.get(table, "people", where, "int", 0 if scenario == "none" else 10)
        if scenario != "none" and people < 1:
            raise self.fail(f"{where}people", f"must be >= 1, got {people}")
        simulator = self.get(table, "simulator", where, "str", "orca")
        if simulator not in ("orca", "social_force"):
            raise self.fail(
                f"{where}simulator", f"must be 'orca' or 'social_force', got {simulator!r}"
            )
        see = self.get(table, "people_see_robot", where, "bool", None)
        return CrowdSpec(
            label, scenario, people, 0.0, 0, None, simulator=simulator, people_see_robot=see
        )

    def budget(self, where: str, table: dict) -> Budget:
        closed = self.kind == "closed_loop"
        allowed = {"time_limit", "max_iterations"} | ({"planner_time_limit"} if closed else set())
        self.no_extra(table, allowed, where)
        limit = self.get(table, "time_limit", where, "float")
        if limit <= 0:
            what = "simulated seconds" if closed else "seconds"
            raise self.fail(f"{where}time_limit", f"must be > 0 {what}, got {limit:g}")
        max_it = self.get(table, "max_iterations", where, "int", None)
        if max_it is not None and max_it < 1:
            raise self.fail(f"{where}max_iterations", f"must be >= 1, got {max_it}")
        planner_limit = self.get(table, "planner_time_limit", where, "float", None)
        if planner_limit is not None and planner_limit <= 0:
            raise self.fail(
                f"{where}planner_time_limit", f"must be > 0 seconds, got {planner_limit:g}"
            )
        return Budget(limit, max_it, planner_limit)

    def map(self, where: str, table: dict, radius: float, unknown: str) -> MapSpec:
        self.no_extra(table, {"map", "label", "queries", "random_queries", "scen"}, where)
        spec = self.get(table, "map", where, "str")
        resolved = spec if _is_bundled(spec) else str((self.base_dir / spec).resolve())
        try:
            grid = _load_grid(resolved)
        except CrowdplanError as exc:
            raise self.fail(f"{where}map", f"{spec!r}: {exc}") from None
        label = self.label(table, where, spec if _is_bundled(spec) else Path(spec).stem)
        queries = [
            self.query(f"{where}queries[{i}].", self.check(q, f"{where}queries[{i}]", "table"))
            for i, q in enumerate(self.get(table, "queries", where, "list", []))
        ]
        rand = self.get(table, "random_queries", where, "table", None)
        if rand is not None:
            queries += self.random_queries(f"{where}random_queries.", rand, grid, radius, unknown)
        scen = self.get(table, "scen", where, "table", None)
        if scen is not None:
            queries += self.scen_queries(f"{where}scen.", scen, grid, resolved)
        if not queries:
            raise self.fail(f"{where}queries", "a map needs queries, random_queries or scen")
        for i, q in enumerate(queries):
            self.check_endpoints(f"{where}queries[{i}]", grid, q, radius, unknown)
        return MapSpec(label, resolved, tuple(queries))

    def query(self, where: str, table: dict) -> Query:
        self.no_extra(table, {"start", "goal"}, where)
        ends = []
        for key in ("start", "goal"):
            value = self.get(table, key, where, "list")
            if len(value) != 2:
                raise self.fail(f"{where}{key}", f"must be [x, y] in metres, got {value!r}")
            ends.append(tuple(self.check(v, f"{where}{key}", "float") for v in value))
        return Query(ends[0], ends[1])

    def scen_queries(
        self, where: str, table: dict, grid: OccupancyGrid, map_path: str
    ) -> list[Query]:
        """``scen = {file, buckets, count}``: queries from a MovingAI scenario file."""
        from crowdplan.maps.movingai import load_movingai_scenarios, scenarios_by_bucket

        self.no_extra(table, {"file", "buckets", "count"}, where)
        rel = self.get(table, "file", where, "str")
        path = (self.base_dir / rel).resolve()
        if not path.is_file():
            raise self.fail(f"{where}file", f"file {rel!r} not found (looked at {path})")
        try:
            by_bucket = scenarios_by_bucket(load_movingai_scenarios(path))
        except CrowdplanError as exc:
            raise self.fail(f"{where}file", str(exc)) from None
        if not by_bucket:
            raise self.fail(f"{where}file", f"{rel!r} has no scenario lines")
        raw_buckets = self.get(table, "buckets", where, "list")
        buckets = [self.check(b, f"{where}buckets[{i}]", "int") for i, b in enumerate(raw_buckets)]
        if not buckets:
            raise self.fail(f"{where}buckets", "needs at least one bucket")
        count = self.get(table, "count", where, "int", 1)
        if count < 1:
            raise self.fail(f"{where}count", f"must be >= 1, got {count}")
        lo, hi = min(by_bucket), max(by_bucket)
        first = by_bucket[lo][0]
        if (first.width, first.height) != (grid.width, grid.height) or grid.resolution != 1.0:
            raise self.fail(
                f"{where}file",
                f"{rel!r} is for a {first.width} x {first.height} MovingAI map "
                f"({first.map_name}); the map is {grid.width} x {grid.height} cells of "
                f"{grid.resolution:g} m (MovingAI maps are read at 1 m)",
            )
        if not _is_bundled(map_path) and Path(first.map_name).name != Path(map_path).name:
            raise self.fail(
                f"{where}file",
                f"{rel!r} is for map {first.map_name!r}, not {Path(map_path).name!r}",
            )
        out: list[Query] = []
        for i, bucket in enumerate(buckets):
            if bucket not in by_bucket:
                raise self.fail(
                    f"{where}buckets[{i}]",
                    f"bucket {bucket} out of range: {rel!r} has buckets {lo}..{hi}"
                    + ("" if len(by_bucket) == hi - lo + 1 else " (with gaps)"),
                )
            lines = by_bucket[bucket]
            if count > len(lines):
                raise self.fail(
                    f"{where}count",
                    f"bucket {bucket} of {rel!r} has {len(lines)} scenarios, {count} asked",
                )
            out += [
                Query(sc.start_xy, sc.goal_xy, optimal_length=sc.optimal_length, bucket=bucket)
                for sc in lines[:count]
            ]
        return out

    def random_queries(
        self, where: str, table: dict, grid: OccupancyGrid, radius: float, unknown: str
    ) -> list[Query]:
        self.no_extra(table, {"count", "seed", "min_distance"}, where)
        count = self.get(table, "count", where, "int")
        seed = self.get(table, "seed", where, "int", 0)
        min_d = self.get(table, "min_distance", where, "float", 0.0)
        if count < 1:
            raise self.fail(f"{where}count", f"must be >= 1, got {count}")
        try:
            return random_queries(grid, count, seed, min_d, radius, unknown)
        except ValueError as exc:
            raise self.fail(f"{where}min_distance", str(exc)) from None

    def check_endpoints(
        self, where: str, grid: OccupancyGrid, query: Query, radius: float, unknown: str
    ) -> None:
        from crowdplan.planners.base import Problem

        try:
            Problem(
                grid, query.start, query.goal, robot_radius=radius, unknown=unknown
            ).check_endpoints()  # type: ignore[arg-type]
        except CrowdplanError as exc:
            raise self.fail(where, str(exc)) from None


# ----------------------------------------------------------------- helpers
# Fields added after the first campaigns were run: left out of a spec's dict
# (and so of its key) when unset, so that recorded runs keep their keys.
_OPTIONAL_KEYS = frozenset(
    {
        "optimal_length",
        "bucket",
        "tracker",
        "simulator",
        "people_see_robot",
        "planner_time_limit",
        "navigator",
    }
)


def _strip_unset(obj: Any) -> Any:
    """``obj`` without the :data:`_OPTIONAL_KEYS` whose value is None (recursively)."""
    if isinstance(obj, dict):
        return {
            k: _strip_unset(v) for k, v in obj.items() if not (k in _OPTIONAL_KEYS and v is None)
        }
    if isinstance(obj, list):
        return [_strip_unset(v) for v in obj]
    return obj


def _is_bundled(spec: str) -> bool:
    from crowdplan.maps.bundled import bundled_maps

    return spec in bundled_maps()


@cache
def _load_grid(spec: str) -> OccupancyGrid:
    """Load a map once per process (validation and every run on a worker share it)."""
    from crowdplan.maps.bundled import load_map

    return load_map(spec)


def random_queries(
    grid: OccupancyGrid,
    count: int,
    seed: int,
    min_distance: float = 0.0,
    robot_radius: float = 0.0,
    unknown: str = "occupied",
) -> list[Query]:
    """``count`` start/goal pairs in the largest free region, at least ``min_distance`` apart.

    Points are cell centres drawn by ``numpy.random.default_rng(seed)``: the
    same seed gives the same queries on any machine.

    Examples
    --------
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((10, 10), np.int8), resolution=1.0)
    >>> qs = random_queries(grid, 2, seed=3, min_distance=5.0)
    >>> len(qs), all(np.hypot(*np.subtract(q.goal, q.start)) >= 5 for q in qs)
    (2, True)
    >>> qs == random_queries(grid, 2, seed=3, min_distance=5.0)
    True
    """
    from scipy import ndimage

    free = ~grid.inflated_mask(robot_radius, unknown)  # type: ignore[arg-type]
    labels, n = ndimage.label(free)  # 4-connected: what the exact collision rule can cross
    if n == 0:
        raise ValueError("the map has no free cell for this robot radius")
    sizes = np.bincount(labels.ravel())[1:]
    iy, ix = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    centres = grid.cell_to_world(np.column_stack([ix, iy]))
    rng = np.random.default_rng(seed)
    out: list[Query] = []
    for _ in range(1000 * count):
        a, b = centres[rng.integers(len(centres), size=2)]
        if np.hypot(*(b - a)) >= max(min_distance, 1e-9):
            out.append(Query(tuple(map(float, a)), tuple(map(float, b))))  # type: ignore[arg-type]
            if len(out) == count:
                return out
    raise ValueError(f"found only {len(out)} of {count} pairs {min_distance:g} m apart")


def check_planner(spec: PlannerSpec) -> None:
    """Raise if the planner or one of its options is unknown or has a bad value.

    Errors about the name carry ``bad_name = True`` so the caller can point at
    the ``planner`` field rather than ``options``.
    """
    options = dict(spec.options)
    if spec.is_ompl:
        _check_ompl_planner(spec.planner[len(OMPL_PREFIX) :], options)
        return
    from crowdplan.core import InvalidArgument, InvalidPlanner
    from crowdplan.planners.base import make_planner, planner_config_type

    try:
        config_type = planner_config_type(spec.planner)
    except InvalidPlanner as exc:
        exc.bad_name = True  # type: ignore[attr-defined]
        raise
    if config_type is not None:  # each option by its declaration: the same rule as Python's
        known = {f.name for f in dataclasses.fields(config_type)}
        for name in sorted(set(options) & known):
            reason = problem(config_type, name, options[name])
            if reason is not None:
                raise InvalidArgument(f"option {name!r} of planner {spec.planner!r} {reason}")
    make_planner(spec.planner, **options)


def _check_ompl_planner(name: str, options: dict[str, Any]) -> None:
    from ompl import base as ob
    from ompl import geometric as og

    cls = getattr(og, name, None)
    if not (isinstance(cls, type) and issubclass(cls, ob.Planner)):
        known = sorted(
            n
            for n in dir(og)
            if isinstance(getattr(og, n), type) and issubclass(getattr(og, n), ob.Planner)
        )
        exc = ValueError(
            f"no OMPL geometric planner {name!r}; ompl.geometric has {', '.join(known)}"
        )
        exc.bad_name = True  # type: ignore[attr-defined]
        raise exc
    if name in _OMPL_UNSAFE:
        exc = ValueError(
            f"OMPL {name} cannot be benchmarked with a Python validity checker: "
            f"{_OMPL_UNSAFE[name]} would deadlock on the GIL (use crowdplan's prmstar)"
        )
        exc.bad_name = True  # type: ignore[attr-defined]
        raise exc
    for key, value in options.items():
        if key == "simplify":  # ompl.tools.Benchmark's request, not a planner setter
            if not isinstance(value, bool):
                raise TypeError(f"OMPL option 'simplify' must be true or false, got {value!r}")
            continue
        if not hasattr(cls, ompl_setter(key)):
            raise ValueError(f"OMPL {name} has no setter {ompl_setter(key)}() for option {key!r}")
        if not isinstance(value, bool | int | float):
            raise TypeError(f"OMPL option {key!r} must be a number or boolean, got {value!r}")


def ompl_setter(option: str) -> str:
    """OMPL setter for a snake_case option: ``goal_bias`` -> ``setGoalBias``.

    >>> ompl_setter("goal_bias")
    'setGoalBias'
    """
    return "set" + "".join(part[:1].upper() + part[1:] for part in option.split("_"))
