"""Scenarios: the thesis's five training and four unseen test layouts (docs/model.md §6), and
your own.

A :class:`ScenarioSpec` says how to lay out an episode (a path generator or explicit waypoints,
random or explicit spheres, a start offset); :meth:`ScenarioSpec.sample` draws one concrete
:class:`Scenario` from a ``numpy.random.Generator``. Built-in specs are looked up by name with
:func:`get_scenario`, which also loads YAML files (see ``load_scenario``)::

    name: zigzag
    waypoints: [[0, 0, 0], [40, 20, 0], [80, -20, -10], [120, 0, 0]]   # or path: {...}
    spheres: [{center: [60, 0, -5], radius: 6}]
    random_spheres: {count: 1, radius: [4, 8]}     # optional, on the path
    start_offset_m: [0, 5]
    seed: 3        # optional: fixes the path and random spheres; the offset still varies
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field
from dataclasses import fields
from pathlib import Path

import numpy as np

from quad_sim.core.config import from_mapping
from quad_sim.core.config import load_yaml
from quad_sim.core.path import QPMI
from quad_sim.core.path import generate_waypoints


@dataclass(frozen=True)
class Scenario:
    """One concrete episode layout (NED, m, rad)."""

    name: str
    waypoints: np.ndarray
    """(n, 3) path waypoints."""
    centers: np.ndarray
    """(K, 3) sphere centres."""
    radii: np.ndarray
    """(K,) sphere radii."""
    start_position: np.ndarray
    """(3,) where the vehicle starts, at rest and level."""
    start_yaw: float
    """Initial heading: the path azimuth at s = 0."""


# Bounds on what a generator may ask for: far beyond any layout, and far below what would have
# the loader's trial draw allocate gigabytes or try for hours (a file's typo of a few zeros).
MAX_WAYPOINTS = 10_000
"""The most waypoints a path generator draws (10,000 draw in ~15 ms)."""
MAX_SPHERES = 1_000
"""The most spheres random obstacles may have (count times the largest wall)."""
MAX_TRIES = 10_000
"""The largest rejection-sampling budget of random obstacles."""


@dataclass(frozen=True)
class PathGenerator:
    """Random waypoints as in docs/model.md §3 (angles in degrees)."""

    n_waypoints: int = 7
    """Number of waypoints n."""
    segment_length: float = 50.0
    """Distance d between waypoints, m."""
    azimuth_deg: tuple[float, float] = (-45.0, 45.0)
    """Uniform range of each segment's azimuth α, deg."""
    elevation_deg: tuple[float, float] = (-45.0, 45.0)
    """Uniform range of each segment's elevation β, deg."""
    straight: bool = False
    """One (α, β) for all segments: a straight line."""
    initial_azimuth_deg: tuple[float, float] = (-180.0, 180.0)
    """Uniform yaw of the whole path about the start (the random initial direction), deg."""

    def __post_init__(self) -> None:
        _check_range('path.azimuth_deg', self.azimuth_deg)
        _check_range('path.elevation_deg', self.elevation_deg, (-90.0, 90.0))
        _check_range('path.initial_azimuth_deg', self.initial_azimuth_deg)
        if self.n_waypoints > MAX_WAYPOINTS:
            raise ValueError(f'path.n_waypoints must be at most {MAX_WAYPOINTS}, got '
                             f'{self.n_waypoints}')
        if self.n_waypoints < 3 or not self.segment_length > 0:
            raise ValueError(
                f'path needs n_waypoints >= 3 and segment_length > 0, got {self.n_waypoints} '
                f'and {self.segment_length}'
            )

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return generate_waypoints(
            rng,
            self.n_waypoints,
            self.segment_length,
            tuple(np.radians(self.azimuth_deg)),
            tuple(np.radians(self.elevation_deg)),
            self.straight,
            tuple(np.radians(self.initial_azimuth_deg)),
        )


@dataclass(frozen=True)
class SphereGenerator:
    """Random obstacles on the path (thesis §3.1, after Havenstrøm et al. 2021).

    Each obstacle is a sphere centred on the path or, with ``wall`` sizes above 1, a wall: a
    row of touching spheres of one radius across the path at a random angle about it, crossing
    the path at a random point along the row. A single on-path sphere can always be passed on
    any side; a wall has to be flown over, under or round its end, as the unseen ``horizontal``
    and ``vertical`` layouts demand.
    """

    count: int = 2
    """How many obstacles."""
    radius: tuple[float, float] = (4.0, 10.0)
    """Uniform range of the radii, m."""
    between: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
    """Range of the obstacles' crossing points along the path, as fractions of its length."""
    wall: tuple[int, int] = (1, 1)
    """Uniform range of the spheres per obstacle (1 = a single sphere, the thesis)."""
    offset: tuple[float, float] = (0.0, 0.0)
    """Uniform range of a single sphere's centre's distance from the path, in radii, in a
    random direction across it (0 = on the path, the thesis; above 1 the path misses it)."""
    max_tries: int = 1000
    """Rejection-sampling budget for non-overlapping obstacles."""

    def __post_init__(self) -> None:
        _check_range('random_spheres.radius', self.radius, (0.0, np.inf))
        _check_range('random_spheres.between', self.between, (0.0, 1.0))
        _check_range('random_spheres.wall', self.wall, (1, np.inf))
        _check_range('random_spheres.offset', self.offset, (0.0, np.inf))
        if self.count < 0:
            raise ValueError(f'random_spheres.count must be >= 0, got {self.count}')
        if self.count * self.wall[1] > MAX_SPHERES or self.max_tries > MAX_TRIES:
            raise ValueError(
                f'random_spheres: count * wall[1] must be at most {MAX_SPHERES} and max_tries '
                f'at most {MAX_TRIES}, got {self.count} * {self.wall[1]} and {self.max_tries}')

    def sample(
        self, rng: np.random.Generator, path: QPMI, end: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``count`` obstacles that overlap neither each other nor the end point."""
        centers, radii = np.zeros((0, 3)), np.zeros(0)
        placed = 0
        for _ in range(self.max_tries):
            if placed == self.count:
                break
            s = np.array([rng.uniform(*self.between) * path.length[0]])
            point, tangent, _, _ = path.point_and_direction(s)
            r = rng.uniform(*self.radius)
            if self.wall[1] > 1:
                c = self._row(rng, point[0], tangent[0], r)
            elif self.offset[1] > 0:  # (no draws otherwise: on-path layouts stay as they were)
                c = point + rng.uniform(*self.offset) * r * _across(rng, tangent[0])
            else:
                c = point
            clear_end = np.all(np.linalg.norm(c - end, axis=-1) > r)
            apart = np.linalg.norm(c[:, None] - centers[None], axis=-1) > r + radii[None]
            if clear_end and np.all(apart):
                centers = np.concatenate((centers, c))
                radii = np.concatenate((radii, np.full(len(c), r)))
                placed += 1
        if placed < self.count:
            raise ValueError(
                f'random_spheres: could not place count={self.count} non-overlapping obstacles '
                f'of radius {self.radius} in {self.max_tries} tries: lower the count or the radii'
            )
        return centers, radii

    def _row(
        self, rng: np.random.Generator, point: np.ndarray, tangent: np.ndarray, radius: float
    ) -> np.ndarray:
        """Centres (n, 3) of a wall of touching spheres across the path at ``point``."""
        n = int(rng.integers(self.wall[0], self.wall[1] + 1))
        row = _across(rng, tangent)
        # Slots 2r apart, shifted so that the path crosses the row anywhere along it.
        slots = np.arange(n) - (n - 1) / 2 + rng.uniform(-0.5, 0.5) * (n - 1)
        return point + 2.0 * radius * slots[:, None] * row


def _across(rng: np.random.Generator, tangent: np.ndarray) -> np.ndarray:
    """A unit vector (3,) normal to ``tangent`` at a uniformly random angle about it."""
    t = tangent / np.linalg.norm(tangent)
    side = np.cross(t, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:  # a vertical path: any horizontal side will do
        side = np.cross(t, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    angle = rng.uniform(0.0, np.pi)
    return np.cos(angle) * side + np.sin(angle) * np.cross(t, side)


@dataclass(frozen=True)
class ScenarioSpec:
    """How to lay out the episodes of a scenario (exactly one of ``path`` and ``waypoints``)."""

    name: str
    """Name used in results and logs."""
    path: PathGenerator | None = None
    """Random waypoints, drawn anew every episode."""
    waypoints: np.ndarray | None = None
    """(n, 3) explicit NED waypoints, m."""
    sphere_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(K, 3) explicit sphere centres, NED, m."""
    sphere_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(K,) explicit sphere radii, m."""
    random_spheres: SphereGenerator | None = None
    """Random spheres on the path, added to the explicit ones."""
    start_offset_m: tuple[float, float] = (0.0, 5.0)
    """Uniform range of the start offset's length (random direction), m."""
    seed: int | None = None
    """Fixes the path and random spheres of every episode (the start offset still varies)."""

    def __post_init__(self) -> None:
        if (self.path is None) == (self.waypoints is None):
            raise ValueError(f'scenario {self.name!r}: give exactly one of path and waypoints')
        if self.waypoints is not None:
            QPMI(np.asarray(self.waypoints, dtype=float))  # validates the shape and spacing
        centers = np.asarray(self.sphere_centers, dtype=float).reshape(-1, 3)
        radii = np.asarray(self.sphere_radii, dtype=float).reshape(-1)
        if len(centers) != len(radii) or np.any(radii <= 0) or not np.all(np.isfinite(centers)):
            raise ValueError(
                f'scenario {self.name!r}: every sphere needs a finite center [x, y, z] and a '
                f'radius > 0, got {len(centers)} centres and radii {radii.tolist()}'
            )
        object.__setattr__(self, 'sphere_centers', centers)
        object.__setattr__(self, 'sphere_radii', radii)
        _check_range(f'{self.name}.start_offset_m', self.start_offset_m, (0.0, np.inf))

    def sample(self, rng: np.random.Generator) -> Scenario:
        """Draw one episode layout; all randomness comes from ``rng`` (and ``seed``)."""
        layout_rng = np.random.default_rng(self.seed) if self.seed is not None else rng
        if self.path is not None:
            waypoints = self.path.sample(layout_rng)
        else:
            waypoints = np.asarray(self.waypoints, dtype=float)
        path = QPMI(waypoints)
        if not np.isfinite(path.length[0]):  # finite waypoints, but too far apart for floats
            raise ValueError(f'scenario {self.name!r}: the path is too long to measure '
                             f'({path.length[0]} m)')
        centers, radii = self.sphere_centers, self.sphere_radii
        if self.random_spheres is not None:
            c, r = self.random_spheres.sample(layout_rng, path, waypoints[-1])
            centers, radii = np.concatenate((centers, c)), np.concatenate((radii, r))
        direction = rng.normal(size=3)
        offset = rng.uniform(*self.start_offset_m) * direction / np.linalg.norm(direction)
        yaw = float(path.direction(np.zeros(1))[0][0])
        return Scenario(self.name, waypoints, centers, radii, waypoints[0] + offset, yaw)


@dataclass(frozen=True)
class ScenarioMix:
    """Episodes drawn from several specs: each episode picks one with the given weights (a
    continuous curriculum mixes easy and hard layouts)."""

    name: str
    specs: tuple[ScenarioSpec, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.specs) != len(self.weights) or not self.specs:
            raise ValueError(f'mix {self.name!r}: give one weight per scenario')
        if min(self.weights) < 0 or sum(self.weights) <= 0:
            raise ValueError(f'mix {self.name!r}: weights must be >= 0 with a positive sum')

    def sample(self, rng: np.random.Generator) -> Scenario:
        p = np.asarray(self.weights, dtype=float)
        return self.specs[rng.choice(len(self.specs), p=p / p.sum())].sample(rng)


def _check_range(
    name: str, value: tuple[float, float], bounds: tuple[float, float] = (-180.0, 180.0)
) -> None:
    lo, hi = value
    if not bounds[0] <= lo <= hi <= bounds[1]:
        raise ValueError(
            f'{name} must be [low, high] with {bounds[0]} <= low <= high <= {bounds[1]}, '
            f'got {list(value)}'
        )


def _straight(length: float = 100.0, n: int = 7) -> np.ndarray:
    return np.stack((np.linspace(0.0, length, n), np.zeros(n), np.zeros(n)), axis=-1)


def _helix(radius: float, turns: float, climb: float, step_deg: float = 30.0) -> np.ndarray:
    """Helix starting at the origin heading +x, turning right, climbing ``climb`` m in all."""
    theta = np.radians(np.arange(0.0, 360.0 * turns + 1e-9, step_deg))
    return np.stack(
        (radius * np.sin(theta), radius * (1 - np.cos(theta)), -climb * theta / theta[-1]),
        axis=-1,
    )


def _dead_end() -> tuple[np.ndarray, np.ndarray]:
    """10 x 10 spheres (radius 6 m, so no ray slips through) on the far half of a 25 m shell
    centred at x = 30 m: the path runs into the cup."""
    ang = np.radians(np.linspace(-81.0, 81.0, 10))
    b, a = np.meshgrid(ang, ang, indexing='ij')
    unit = np.stack((np.cos(a) * np.cos(b), np.sin(a) * np.cos(b), -np.sin(b)), -1)
    return np.array([30.0, 0.0, 0.0]) + 25.0 * unit.reshape(-1, 3), np.full(100, 6.0)


def _column(axis: int) -> tuple[np.ndarray, np.ndarray]:
    """7 spheres of radius 5 m, 10 m apart, centred on the path at x = 50 m along ``axis``."""
    centers = np.zeros((7, 3))
    centers[:, 0] = 50.0
    centers[:, axis] = np.arange(-30.0, 31.0, 10.0)
    return centers, np.full(7, 5.0)


def _builtin() -> dict[str, ScenarioSpec]:
    flat = PathGenerator(elevation_deg=(0.0, 0.0))
    helix = _helix(radius=18.0, turns=1.5, climb=40.0)
    dead_end, column_v, column_h = _dead_end(), _column(2), _column(1)
    specs = [
        ScenarioSpec('simple-1d', PathGenerator(
            azimuth_deg=(0.0, 0.0), elevation_deg=(0.0, 0.0), initial_azimuth_deg=(0.0, 0.0))),
        ScenarioSpec('1d', PathGenerator(straight=True)),
        ScenarioSpec('2d', flat),
        ScenarioSpec('3d', PathGenerator()),
        ScenarioSpec('3d-obstacles', PathGenerator(), random_spheres=SphereGenerator()),
        # Not the thesis's: single spheres and walls of up to 7 across 3D paths, for training.
        ScenarioSpec('3d-walls', PathGenerator(),
                     random_spheres=SphereGenerator(radius=(4.0, 8.0), wall=(1, 7))),
        # Not the thesis's either: the 3d-obstacles spheres moved off the path by up to 1.3
        # radii, so that some need only a small detour (and some none): a detour can be found
        # before it is needed in full.
        ScenarioSpec('3d-offset', PathGenerator(),
                     random_spheres=SphereGenerator(offset=(0.0, 1.3))),
        ScenarioSpec('sphere', waypoints=helix,
                     sphere_centers=np.array([[0.0, 18.0, -20.0]]), sphere_radii=np.array([12.0])),
        ScenarioSpec('dead-end', waypoints=_straight(), sphere_centers=dead_end[0],
                     sphere_radii=dead_end[1]),
        ScenarioSpec('vertical', waypoints=_straight(), sphere_centers=column_v[0],
                     sphere_radii=column_v[1]),
        ScenarioSpec('horizontal', waypoints=_straight(), sphere_centers=column_h[0],
                     sphere_radii=column_h[1]),
    ]
    return {s.name: s for s in specs}


BUILTIN: dict[str, ScenarioSpec] = _builtin()
TRAINING: tuple[str, ...] = ('simple-1d', '1d', '2d', '3d', '3d-obstacles')
"""The thesis's training scenarios (``3d-walls`` and ``3d-offset`` are the project's own, not
among them)."""
UNSEEN: tuple[str, ...] = ('sphere', 'dead-end', 'vertical', 'horizontal')


def get_scenario(
    name_or_file: str | Path | ScenarioSpec | ScenarioMix,
) -> ScenarioSpec | ScenarioMix:
    """A built-in scenario by name, or one loaded from a ``.yaml``/``.yml`` file."""
    if isinstance(name_or_file, (ScenarioSpec, ScenarioMix)):
        return name_or_file
    key = str(name_or_file)
    if key in BUILTIN:
        return BUILTIN[key]
    if key.endswith(('.yaml', '.yml')):
        return load_scenario(key)
    raise ValueError(
        f'unknown scenario {key!r}: expected one of {sorted(BUILTIN)} or a path to a .yaml file'
    )


def load_scenario(file: str | Path) -> ScenarioSpec:
    """Load a :class:`ScenarioSpec` from YAML; errors name the file and the field.

    Spheres are given as a list ``spheres: [{center: [x, y, z], radius: r}, ...]``.
    """
    data = load_yaml(file)
    where = str(file)
    # The spheres' own keys are the spec's; a file gives them as `spheres`.
    keys = {f.name for f in fields(ScenarioSpec)} - {'sphere_centers', 'sphere_radii'}
    unknown = sorted(set(data) - keys - {'spheres'}, key=str)  # (YAML keys of any type)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {unknown}; expected some of '
                         f'{sorted(keys | {"spheres"})}')
    spheres = data.pop('spheres', [])
    if not isinstance(spheres, list) or not all(
        isinstance(s, dict) and set(s) == {'center', 'radius'} for s in spheres
    ):
        raise ValueError(f'{where}: spheres must be a list of {{center: [x, y, z], radius: r}}')
    data.setdefault('name', Path(file).stem)
    try:
        data['sphere_centers'] = np.asarray([s['center'] for s in spheres], float).reshape(-1, 3)
        data['sphere_radii'] = np.asarray([s['radius'] for s in spheres], float).reshape(-1)
    except (TypeError, ValueError, OverflowError) as err:
        raise ValueError(f'{where}: spheres: {err}') from None
    spec = from_mapping(ScenarioSpec, data, where)
    try:  # a layout that can never be drawn (random_spheres that cannot fit) fails now
        spec.sample(np.random.default_rng(0))
    except ValueError as err:
        raise ValueError(f'{where}: {err}') from None
    return spec
