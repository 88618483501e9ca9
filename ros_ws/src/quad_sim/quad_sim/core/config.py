"""Configuration: frozen dataclasses built from YAML, with errors that name file and field.

:func:`from_mapping` builds any of the core's config dataclasses from a mapping, converting
lists to tuples or arrays and nested mappings to nested dataclasses, and rejects unknown keys
by name; a field a release moved to another section is read from its old place, with a
warning. :class:`SimConfig` bundles what the simulator needs; its defaults are the thesis's.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quad_sim.core.vehicle.actions import ACTIONS
from quad_sim.core.vehicle.actions import ActionSpace
from quad_sim.core.vehicle.actions import RateCommand
from quad_sim.core.vehicle.actions import VelocityCommand
from quad_sim.core.vehicle.autopilot import AutopilotGains
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.vehicle.guidance import LOOKAHEADS_M
from quad_sim.core.vehicle.guidance import checked_blend_speed
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.dynamics import MODELS
from quad_sim.core.world.dynamics import Model
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.lidar import LidarConfig
from quad_sim.core.world.reward import RewardConfig


def load_yaml(file: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; a missing file, bad YAML or a non-mapping is a clear error."""
    path = Path(file)
    if not path.is_file():
        raise FileNotFoundError(f'config file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except UnicodeDecodeError as err:
        raise ValueError(f'{path}: not UTF-8 text ({err.reason} at byte {err.start})') from None
    except RecursionError:  # PyYAML composes nested nodes recursively
        raise ValueError(f'{path}: invalid YAML: nested too deeply') from None
    except (yaml.YAMLError, ValueError, OverflowError) as err:
        # PyYAML's constructors raise plain ValueErrors (`!!int x`, a 13th month, an integer
        # of more than 4300 digits) without the file.
        raise ValueError(f'{path}: invalid YAML: {err}') from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f'{path}: expected a mapping at the top level, got {type(data).__name__}')
    return data


def _convert(value: Any, hint: Any, where: str) -> Any:  # noqa: C901 (one case per type)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], where)
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ValueError(f'{where}: {value!r} is not one of {typing.get_args(hint)}')
        return value
    if dataclasses.is_dataclass(hint):
        if isinstance(value, str) and hasattr(hint, 'from_name'):
            return hint.from_name(value)  # a named profile (Disturbances)
        if not isinstance(value, Mapping):
            raise ValueError(f'{where}: expected a mapping, got {value!r}')
        return from_mapping(hint, value, where)
    if hint is np.ndarray:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f'{where}: expected numbers, got {value!r}') from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{where}: contains NaN or inf')
        return arr
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            raise ValueError(f'{where}: expected a list, got {value!r}')
        if args and args[-1] is not Ellipsis and len(value) != len(args):
            raise ValueError(f'{where}: expected {len(args)} values, got {list(value)}')
        item = args[0] if args else Any
        return tuple(_convert(v, item, f'{where}[{i}]') for i, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{where}: expected a number, got {value!r}')
        try:
            number = float(value)
        except OverflowError:  # an integer beyond any float
            number = math.inf
        if not math.isfinite(number):
            raise ValueError(f'{where}: must be finite, got {value!r}')
        return number
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{where}: expected an integer, got {value!r}')
        return value
    if hint is bool or hint is str:
        if not isinstance(value, hint):
            raise ValueError(f'{where}: expected a {hint.__name__}, got {value!r}')
        return value
    return value


def from_mapping(cls: type, data: Mapping[str, Any], where: str = 'config') -> Any:
    """Build dataclass ``cls`` from ``data``; ``where`` prefixes every error message."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    data = moved_fields(hints, data, where)
    # Fields a release removed: files written before it still load where they hold the
    # neutral value (to_mapping wrote every field), and say so where they do not.
    removed = getattr(cls, 'REMOVED_FIELDS', {})
    for key in [k for k in data if k in removed]:
        if data[key] != removed[key]:
            raise ValueError(f'{where}: {key} was removed in 0.5.0 (it was unused); only its '
                             f'neutral value {removed[key]!r} loads, got {data[key]!r}')
        data = {k: v for k, v in data.items() if k != key}
    unknown = sorted(set(data) - set(fields), key=str)  # (YAML keys may be of any type)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {unknown}; expected some of {sorted(fields)}')
    kwargs = {k: _convert(v, hints[k], f'{where}: {k}') for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError, ArithmeticError) as err:
        # (ArithmeticError: a validation's arithmetic on an absurd value, such as a size)
        raise ValueError(f'{where}: {err}') from None


def moved_fields(hints: Mapping[str, Any], data: Mapping[str, Any],
                 where: str) -> Mapping[str, Any]:
    """``data`` (of the sections typed ``hints``) with each field that a release moved out of
    its section (the section type's ``MOVED_FIELDS``: field name to new section) moved to its
    new place, with a :class:`FutureWarning` for each section it left; a field given in both
    places, differently, is an error."""
    out: dict[str, Any] | None = None
    for name, hint in hints.items():
        moved = getattr(hint, 'MOVED_FIELDS', {})
        section = data.get(name)
        keys = [k for k in section if k in moved] if isinstance(section, Mapping) else []
        if not keys:
            continue
        if out is None:
            out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in data.items()}
        for key in keys:
            target = out.setdefault(moved[key], {})
            if not isinstance(target, dict):
                raise ValueError(f'{where}: {moved[key]}: expected a mapping, got {target!r}')
            value = out[name].pop(key)
            if key in target and target[key] != value:
                raise ValueError(f'{where}: {name}.{key} ({value!r}) moved to '
                                 f'{moved[key]}.{key}, which says {target[key]!r}: give one')
            target[key] = value
        places = ', '.join(f'{name}.{k} to {moved[k]}.{k}' for k in keys)
        warnings.warn(f'{where}: read from their old place: {places} moved in 0.6.0 (write '
                      'them in their new one)', FutureWarning, stacklevel=3)
    return data if out is None else out


def to_mapping(obj: Any) -> dict[str, Any]:
    """The inverse of :func:`from_mapping`: a dataclass as plain YAML-ready values."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return to_mapping(value)
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value

    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Everything the simulator needs besides the scenario; defaults are the thesis's."""

    params: QuadParams = QuadParams()
    """Vehicle parameters."""
    model: Model = 'rigid_body'
    """``rigid_body`` (with m ω×v) or ``thesis`` (the thesis equations exactly)."""
    lidar: LidarConfig = LidarConfig()
    """Rangefinder grid."""
    reward: RewardConfig = RewardConfig()
    """Reward weights."""
    episode: EpisodeRules = EpisodeRules()
    """When an episode ends: collision, the path's end, the reward floor, the time
    limit."""
    lookaheads: tuple[float, ...] = LOOKAHEADS_M
    """Look-ahead distances Δ of the observation, m."""
    action: ActionSpace = 'rotor_forces'
    """What actions mean: the thesis's four rotor forces, collective thrust and body rates
    through the autopilot's rate loop (:class:`RateCommand`), or a velocity relative to the
    path's line of sight through all of the autopilot's loops (:class:`VelocityCommand`)."""
    rate_command: RateCommand = RateCommand()
    """Scaling of ``rate_command`` actions."""
    velocity_command: VelocityCommand = VelocityCommand()
    """Scaling of ``velocity_command`` actions."""
    prevention: CollisionPrevention = CollisionPrevention()
    """Collision prevention under ``velocity_command`` actions (default off), from the
    LIDAR's returns."""
    autopilot: AutopilotGains = AutopilotGains()
    """Tuning of the autopilot's loops (and the baseline's cruise speed)."""
    disturbances: Disturbances = Disturbances()
    """Wind, drag, model error, sensor noise and latency (docs/model.md §13); the default is
    the ideal world (the ``ideal`` profile)."""
    decision_interval: int = 1
    """Steps per decision: a controller's action is held for this many steps (the inner loops
    still run at every step, on the state of that step). One step of the Gymnasium envs is
    one decision; 1 is the thesis's."""
    observe_action: bool = False
    """Whether the observation carries the action held over the last decision (key
    ``action``, zeros at an episode's start; not in the thesis): with it a policy can keep
    to the side of an obstacle it has chosen instead of deciding afresh every decision."""
    course_blend_speed: float = 0.0
    """Below this speed (m/s) the course and elevation the path errors are measured from
    (observation, reward, the autopilot's line of sight) blend from the velocity's towards the
    level heading (:func:`~quad_sim.core.vehicle.guidance.vehicle_course`); 0: the velocity's
    (docs/model.md §4), which is undefined at rest and flips with every small change of a slow
    velocity. Not in the thesis."""

    def __post_init__(self) -> None:
        if not (isinstance(self.decision_interval, int) and self.decision_interval >= 1):
            raise ValueError(f'decision_interval must be an integer >= 1, got '
                             f'{self.decision_interval!r}')
        if self.action not in ACTIONS:
            raise ValueError(f'action must be one of {ACTIONS}, got {self.action!r}')
        if self.model not in MODELS:
            raise ValueError(f'model must be one of {MODELS}, got {self.model!r}')
        checked_blend_speed(self.course_blend_speed, 'course_blend_speed')
        if self.reward.lookahead not in self.lookaheads:
            raise ValueError(
                f'reward.lookahead {self.reward.lookahead} must be one of the lookaheads '
                f'{self.lookaheads}'
            )

    STAGE_FIELDS = ('reward', 'episode', 'velocity_command', 'prevention', 'autopilot')
    """The sections a curriculum stage can change while a simulator runs
    (:meth:`~quad_sim.core.simulator.BatchSimulator.set_sections`)."""

    @property
    def prevents_collisions(self) -> bool:
        """Whether its actions fly through collision prevention, from the LIDAR's returns
        (:attr:`CollisionPrevention.stop_distance`)."""
        return self.action == 'velocity_command' and self.prevention.active

    def with_profile(self, profile: str | Path | Disturbances) -> SimConfig:
        """This config in another world: a profile's name or file, or its disturbances."""
        from quad_sim.core.world.disturbances import load_profile

        if not isinstance(profile, Disturbances):
            profile = load_profile(profile)
        return dataclasses.replace(self, disturbances=profile)

    @classmethod
    def from_yaml(cls, file: str | Path) -> SimConfig:
        return from_mapping(cls, load_yaml(file), str(file))
