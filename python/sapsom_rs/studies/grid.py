"""A study's grid: settings x seeds, and the tasks it makes.

A **setting** is a name and a mapping of parameter overrides (dotted names of
the experiment's config fields, ``rows`` or ``balancing.episodes`` or
``beyond.recipe.planning.discount``); a **task** is one setting on one seed,
identified by :attr:`Task.id`, a hash of the experiment, the overrides and the
seed only (the setting's display name is not in it, so renaming a setting
keeps its finished runs).

A grid file is TOML::

    experiment = "reproduce"     # optional: must agree with the command's EXPERIMENT
    seeds = "0-19"               # optional: the command's --seeds wins
    backend = "native"           # optional: the command's --backend wins

    [base]                       # overrides every setting starts from
    quick = true

    [grid]                       # the cartesian product of these values
    rows = [8, 12]
    "balancing.episodes" = [10, 20]

    [[settings]]                 # and/or named settings (each crossed with [grid])
    name = "paper"
    [[settings]]
    name = "value planner"
    "beyond.recipe.planning.discount" = 0.9

Every setting is ``base | settings[i] | one grid point`` (later ones win).
Errors are :class:`StudyError` (a ``ValueError``, via
:class:`sapsom_rs.SapSomError`), with the file and the offending key named.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sapsom_rs._core import SapSomError

__all__ = ["Grid", "Setting", "StudyError", "Task", "parse_seeds", "read_grid"]

#: Parameter values a grid may hold (TOML's scalars and arrays of them).
Value = bool | int | float | str | list[Any] | None


class StudyError(SapSomError):
    """A study's grid, seeds, settings or output folder is invalid."""


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-19"``, ``"3"``, ``"0-4,10,12-13"``: inclusive ranges and single
    seeds, comma-separated, in the order given; duplicates are an error."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        first, dash, last = part.partition("-")
        try:
            low = int(first)
            high = int(last) if dash else low
        except ValueError:
            raise StudyError(
                f"bad seeds {text!r}: {part!r} is not a seed or a range like 0-19"
            ) from None
        if low < 0 or high < low:
            raise StudyError(f"bad seeds {text!r}: {part!r} is not a range of seeds >= 0")
        seeds.extend(range(low, high + 1))
    if len(set(seeds)) != len(seeds):
        raise StudyError(f"bad seeds {text!r}: a seed is listed twice")
    return tuple(seeds)


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Setting:
    """A named set of parameter overrides."""

    name: str
    params: Mapping[str, Value] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": dict(self.params)}


@dataclass(frozen=True)
class Task:
    """One setting on one seed."""

    experiment: str
    setting: Setting
    seed: int

    @property
    def id(self) -> str:
        """16 hex digits of SHA-256 over the experiment, the overrides and the
        seed (canonical JSON): stable across runs, machines and renames."""
        key = {
            "experiment": self.experiment,
            "params": dict(self.setting.params),
            "seed": self.seed,
        }
        return hashlib.sha256(_canonical(key).encode()).hexdigest()[:16]


def _name(params: Mapping[str, Value]) -> str:
    return ", ".join(f"{k}={_canonical(v)}" for k, v in params.items()) or "default"


@dataclass(frozen=True)
class Grid:
    """Settings x seeds of one experiment."""

    experiment: str
    settings: tuple[Setting, ...]
    seeds: tuple[int, ...]

    def __post_init__(self) -> None:
        if not self.settings:
            raise StudyError("a study needs at least one setting")
        if not self.seeds:
            raise StudyError("a study needs at least one seed")
        keys = [_canonical(dict(s.params)) for s in self.settings]
        if len(set(keys)) != len(keys):
            raise StudyError("two settings have the same parameters")
        names = [s.name for s in self.settings]
        if len(set(names)) != len(names):
            raise StudyError(f"setting names must differ: {names}")

    def tasks(self) -> list[Task]:
        """Every (setting, seed), settings outer, seeds inner."""
        return [Task(self.experiment, s, seed) for s in self.settings for seed in self.seeds]

    @classmethod
    def single(
        cls,
        experiment: str,
        seeds: Sequence[int],
        params: Mapping[str, Value],
        name: str | None = None,
    ) -> Grid:
        """One setting (``params``) over ``seeds``."""
        params = dict(params)
        return cls(experiment, (Setting(name or _name(params), params),), tuple(seeds))


def _load_toml(path: Path) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise StudyError(
                "reading a grid file on Python 3.10 needs tomli (pip install tomli)"
            ) from None
    try:
        with path.open("rb") as f:
            data: dict[str, Any] = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: not valid TOML ({e})") from None
    return data


def _params(table: Any, where: str) -> dict[str, Value]:
    if not isinstance(table, Mapping):
        raise StudyError(f"{where} must be a table of parameter = value")
    out: dict[str, Value] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            # [base.balancing] episodes = 10  ->  "balancing.episodes"
            for inner, v in _params(value, f"{where}.{key}").items():
                out[f"{key}.{inner}"] = v
        else:
            out[str(key)] = value
    return out


#: The backend of a study that names none (the reproduction's default).
DEFAULT_BACKEND = "gymnasium"

_TOP_KEYS = {"experiment", "seeds", "backend", "base", "grid", "settings"}


def read_grid(
    path: Path,
    *,
    experiment: str,
    seeds: Sequence[int] | None = None,
    backend: str | None = None,
) -> Grid:
    """The grid of a TOML file (see the module docstring). ``seeds`` and
    ``backend`` (the command's ``--seeds`` and ``--backend``) override the
    file's; the backend is always one of the parameters (``gymnasium`` if
    neither names one), so runs on different backends never share an id."""
    data = _load_toml(path)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise StudyError(f"{path}: unknown keys {unknown}; a grid file has {sorted(_TOP_KEYS)}")
    named = data.get("experiment", experiment)
    if named != experiment:
        raise StudyError(f"{path} is a grid for {named!r}, not for {experiment!r}")
    if seeds is None:
        if "seeds" not in data:
            raise StudyError(f'{path} names no seeds: give --seeds or seeds = "0-19"')
        seeds = parse_seeds(str(data["seeds"]))
    common: dict[str, Value] = {"backend": backend or data.get("backend", DEFAULT_BACKEND)}
    common.update(_params(data.get("base", {}), "[base]"))
    if backend is not None:
        common["backend"] = backend

    grid: dict[str, list[Value]] = {}
    for key, values in _params(data.get("grid", {}), "[grid]").items():
        if not isinstance(values, list) or not values:
            raise StudyError(f"{path}: [grid] {key} must be a non-empty array of values")
        grid[key] = values
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]

    listed = data.get("settings", [{}])
    if not isinstance(listed, list) or not listed:
        raise StudyError(f"{path}: settings must be an array of tables ([[settings]])")
    settings = []
    for i, entry in enumerate(listed):
        params = _params(entry, f"[[settings]] {i + 1}")
        name = params.pop("name", None)
        if name is not None and not isinstance(name, str):
            raise StudyError(f"{path}: [[settings]] {i + 1}: name must be a string")
        for point in points:
            merged = {**common, **params, **point}
            label = name if name is not None else _name({**params, **point})
            if name is not None and point:
                label = f"{name}, {_name(point)}"
            settings.append(Setting(label, merged))
    return Grid(experiment, tuple(settings), tuple(seeds))
