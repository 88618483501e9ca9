"""The real world's departures from the ideal twin (docs/model.md §13): wind through drag,
model error, rotor lag, a noisy state estimate, a noisy LIDAR and latency.

:class:`Disturbances` is ``SimConfig.disturbances``; its defaults are the ideal world, in
which the simulator runs exactly the arithmetic it ran before disturbances existed. Named
profiles (``ideal``, ``realistic``, ``harsh``; :func:`load_profile`) live in
``quad_sim/profiles/`` with the source of every figure. :class:`WorldState` holds what the
disturbances carry from step to step for N vehicles; every draw is keyed by the episode and
its step (:mod:`quad_sim.core.world.noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from quad_sim.core.world import noise
from quad_sim.core.world.dynamics import QuadParams

PROFILES_DIR = Path(__file__).resolve().parents[2] / 'profiles'
"""Where the named profiles are installed."""

FT = 0.3048
"""A foot, m (MIL-F-8785C states its formulas in feet)."""


def _range(name: str, value: tuple[float, float], low: float = 0.0,
           high: float = math.inf, open_low: bool = False) -> None:
    lo, hi = value
    ok_low = lo > low if open_low else lo >= low
    if not (ok_low and lo <= hi <= high):
        bound = f'> {low}' if open_low else f'>= {low}'
        raise ValueError(f'{name} must be [low, high] with low {bound} and low <= high'
                         f'{f" <= {high}" if high < math.inf else ""}, got {list(value)}')


def _at_least(name: str, value: float, low: float = 0.0) -> None:
    if not value >= low:
        raise ValueError(f'{name} must be >= {low}, got {value}')


@dataclass(frozen=True)
class Wind:
    """A steady horizontal wind plus Dryden turbulence (MIL-F-8785C, low altitude)."""

    mean_speed: tuple[float, float] = (0.0, 0.0)
    """Range of the steady wind's speed W, m/s, drawn uniformly per episode; its direction
    is horizontal and uniform."""
    turbulence: tuple[float, float] = (0.0, 0.0)
    """Range of the turbulence intensity, drawn uniformly per episode, as a multiple of the
    specification's ``σ_w = 0.1 W`` (W the steady wind, standing for the wind at 20 ft): 1 is
    the specification's relation, 2 doubles it (its step from light to moderate)."""
    altitude: float = 10.0
    """Altitude h of the length scales and intensity ratios, m (the low-altitude formulas
    hold for 10 to 1000 ft)."""

    def __post_init__(self) -> None:
        _range('wind.mean_speed', self.mean_speed, 0.0, 50.0)
        _range('wind.turbulence', self.turbulence, 0.0, 10.0)
        if not 10 * FT <= self.altitude <= 1000 * FT:
            raise ValueError(f'wind.altitude must be in [{10 * FT:.3f}, {1000 * FT:.1f}] m (the '
                             f'low-altitude model), got {self.altitude}')

    @property
    def scales(self) -> tuple[np.ndarray, np.ndarray]:
        """Length scales (L_u, L_v, L_w), m, and the intensity ratios σ_i / σ_w at the
        altitude: ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` and
        ``σ_u / σ_w = σ_v / σ_w = 1 / (0.177 + 0.000823 h)^0.4`` (h in ft)."""
        h = self.altitude / FT
        base = 0.177 + 0.000823 * h
        lu = h / base**1.2 * FT
        ratio = 1.0 / base**0.4
        return np.array([lu, lu, h * FT]), np.array([ratio, ratio, 1.0])

    @property
    def active(self) -> bool:
        return self.mean_speed[1] > 0


@dataclass(frozen=True)
class Aero:
    """Aerodynamic drag on the airspeed (the velocity relative to the air), body frame:
    ``F = -m D v_a - c_D ∘ |v_a| v_a`` (linear rotor drag, quadratic parasitic drag)."""

    rotor_drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """D: linear rotor drag over the mass, per body axis (FRD), 1/s."""
    parasitic_drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """c_D: quadratic parasitic drag per body axis, N/(m/s)²."""

    def __post_init__(self) -> None:
        for name in ('rotor_drag', 'parasitic_drag'):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0:
                raise ValueError(f'aero.{name} must be three values >= 0, got '
                                 f'{list(getattr(self, name))}')

    @property
    def active(self) -> bool:
        return max(self.rotor_drag) > 0 or max(self.parasitic_drag) > 0


@dataclass(frozen=True)
class Airframe:
    """Rotor lag and per-episode randomisation of the vehicle (domain randomisation): each
    scale multiplies the nominal ``QuadParams`` value, drawn uniformly per episode."""

    rotor_time_constant: float = 0.0
    """τ of each rotor's first-order response to its commanded force, s (0: instant)."""
    mass: tuple[float, float] = (1.0, 1.0)
    """Scale of the mass."""
    inertia: tuple[float, float] = (1.0, 1.0)
    """Scale of each principal moment of inertia (drawn per axis)."""
    arm_length: tuple[float, float] = (1.0, 1.0)
    """Scale of the arm length."""
    thrust: tuple[float, float] = (1.0, 1.0)
    """Scale of each rotor's thrust coefficient (drawn per rotor): its force per commanded
    newton."""
    torque: tuple[float, float] = (1.0, 1.0)
    """Scale of the rotor drag-moment coefficient λ."""

    def __post_init__(self) -> None:
        _at_least('airframe.rotor_time_constant', self.rotor_time_constant)
        for name in ('mass', 'inertia', 'arm_length', 'thrust', 'torque'):
            _range(f'airframe.{name}', getattr(self, name), 0.0, 10.0, open_low=True)

    @property
    def randomised(self) -> bool:
        return any(getattr(self, n) != (1.0, 1.0)
                   for n in ('mass', 'inertia', 'arm_length', 'thrust', 'torque'))


@dataclass(frozen=True)
class Estimate:
    """The state estimate the vehicle side flies on: the true state plus a bias drifting as a
    first-order Gauss-Markov process and white noise, per component, 1σ."""

    position: float = 0.0
    """White noise on the position, m."""
    velocity: float = 0.0
    """White noise on the body velocity, m/s."""
    attitude: float = 0.0
    """White noise on the attitude (a small rotation per body axis), deg."""
    rate: float = 0.0
    """White noise on the body rates, rad/s."""
    position_bias: float = 0.0
    """Stationary σ of the position bias, m."""
    velocity_bias: float = 0.0
    """Stationary σ of the velocity bias, m/s."""
    attitude_bias: float = 0.0
    """Stationary σ of the attitude bias, deg."""
    rate_bias: float = 0.0
    """Stationary σ of the rate bias, rad/s."""
    bias_time: float = 60.0
    """Correlation time of the biases, s."""

    def __post_init__(self) -> None:
        for name in _ESTIMATE_SIGMAS:
            _at_least(f'estimate.{name}', getattr(self, name))
        if not self.bias_time > 0:
            raise ValueError(f'estimate.bias_time must be > 0, got {self.bias_time}')

    @property
    def sigmas(self) -> tuple[np.ndarray, np.ndarray]:
        """White and bias σ (12,) each, in the packed error's order: position, velocity,
        attitude (rad), rates."""
        def row(p, v, a, r):
            return np.repeat([p, v, math.radians(a), r], 3)
        return (row(self.position, self.velocity, self.attitude, self.rate),
                row(self.position_bias, self.velocity_bias, self.attitude_bias, self.rate_bias))

    @property
    def active(self) -> bool:
        return any(getattr(self, name) > 0 for name in _ESTIMATE_SIGMAS)


_ESTIMATE_SIGMAS = ('position', 'velocity', 'attitude', 'rate', 'position_bias',
                    'velocity_bias', 'attitude_bias', 'rate_bias')


@dataclass(frozen=True)
class LidarNoise:
    """What a real rangefinder adds to each ray of a scan."""

    range_sigma: float = 0.0
    """Gaussian noise on a return's range, m."""
    dropout: float = 0.0
    """Probability that a ray reads no return (the maximum range)."""
    spurious: float = 0.0
    """Probability that a ray that is not dropped reads a spurious return, uniform between 0
    and its true range (dust, rain, a stray reflection)."""

    def __post_init__(self) -> None:
        _at_least('lidar.range_sigma', self.range_sigma)
        for name in ('dropout', 'spurious'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'lidar.{name} must be a probability in [0, 1], got '
                                 f'{getattr(self, name)}')

    @property
    def active(self) -> bool:
        return self.range_sigma > 0 or self.dropout > 0 or self.spurious > 0


@dataclass(frozen=True)
class Disturbances:
    """``SimConfig.disturbances``: everything off is the ideal world."""

    wind: Wind = Wind()
    aero: Aero = Aero()
    airframe: Airframe = Airframe()
    estimate: Estimate = Estimate()
    lidar: LidarNoise = LidarNoise()
    latency: float = 0.0
    """Delay from the state a decision is made on to the moment its command acts, s
    (rounded to whole steps; the previous command acts until then)."""
    name: str = ''
    """The profile's name (a profile file's stem by default), carried into results."""

    def __post_init__(self) -> None:
        _at_least('latency', self.latency)
        if self.latency > 1.0:
            raise ValueError(f'latency must be <= 1 s, got {self.latency}')

    @classmethod
    def from_name(cls, name: str) -> Disturbances:
        """A profile by name or file (what a config file's ``disturbances: realistic``
        means)."""
        return load_profile(name)

    @property
    def label(self) -> str:
        """What results call this world: its name, else ``ideal`` or ``custom``."""
        if self.name:
            return self.name
        return 'ideal' if self == Disturbances() else 'custom'

    def latency_steps(self, step_size: float) -> int:
        return round(self.latency / step_size)

    @property
    def world(self) -> bool:
        """Whether the world differs from the ideal one (wind, drag, airframe)."""
        return (self.wind.active or self.aero.active or self.airframe.randomised
                or self.airframe.rotor_time_constant > 0)


def profile_file(name: str | Path) -> Path:
    """The file of a named profile (``ideal``, ``realistic``, ``harsh``) or a path."""
    path = Path(name)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        return path
    file = PROFILES_DIR / f'{name}.yaml'
    if not file.is_file():
        known = sorted(p.stem for p in PROFILES_DIR.glob('*.yaml'))
        raise FileNotFoundError(f'no disturbance profile {str(name)!r}: give one of {known} '
                                'or a YAML file')
    return file


def load_profile(name: str | Path) -> Disturbances:
    """A profile by name or file; errors name the file and field."""
    from quad_sim.core.config import from_mapping
    from quad_sim.core.config import load_yaml

    file = profile_file(name)
    data = load_yaml(file)
    data.setdefault('name', file.stem)
    return from_mapping(Disturbances, data, str(file))


class Body(NamedTuple):
    """The vehicles' physical values as the integrator takes them, (N,) arrays: mass (kg),
    arm length (m), λ (m) and the principal inertias (kg m²)."""

    mass: np.ndarray
    arm_length: np.ndarray
    yaw_moment_coef: np.ndarray
    ix: np.ndarray
    iy: np.ndarray
    iz: np.ndarray

    @classmethod
    def nominal(cls, params: QuadParams, n: int) -> Body:
        ix, iy, iz = params.inertia
        return cls(*(np.full(n, v) for v in (params.mass, params.arm_length,
                                             params.yaw_moment_coef, ix, iy, iz)))

    def rows(self) -> list[tuple]:
        """Per-row tuples of floats (the integrator's small-batch path)."""
        return list(zip(*(a.tolist() for a in self)))


class WorldState:
    """What the disturbances carry between steps for N vehicles: the episode keys, the wind
    (steady part and the Dryden filters' states), the randomised airframe, the rotors'
    forces, and the estimate's biases.

    Args:
        n: N.
        config: the disturbances.
        params: the nominal vehicle.

    Attributes:
        keys (ndarray (N,) uint64): the episodes' keys
            (:func:`~quad_sim.core.world.noise.episode_key`).
        mean_wind (ndarray (N, 3)): the steady wind, NED, m/s.
        sigma (ndarray (N, 3)), decay (ndarray (N, 3)): the turbulence's σ (u, v, w), m/s, and
            its filters' per-step decay exp(-V dt / L).
        filters (ndarray (N, 5)): the filters' states (u; v's two stages; w's two stages).
        body (Body): the randomised airframe; thrust_scale (ndarray (N, 4)): each rotor's.
        rotors (ndarray (N, 4)): the forces the rotors give, N.
        bias (ndarray (N, 12)): the estimate's biases (position m, velocity m/s, attitude rad,
            rates rad/s).
    """

    def __init__(self, n: int, config: Disturbances, params: QuadParams) -> None:
        self.config = config
        self.params = params
        self.dt = params.step_size
        self.keys = np.zeros(n, dtype=np.uint64)
        self.mean_wind = np.zeros((n, 3))
        self.sigma = np.zeros((n, 3))
        self.decay = np.zeros((n, 3))
        self.filters = np.zeros((n, 5))  # u; v's two stages; w's two stages
        self.body = Body.nominal(params, n)
        self.thrust_scale = np.ones((n, 4))
        self.rotors = np.full((n, 4), params.hover_force)
        self.bias = np.zeros((n, 12))
        self._white, self._bias_sigma = config.estimate.sigmas
        tau = config.estimate.bias_time
        self._bias_decay = math.exp(-self.dt / tau)
        rotor_tau = config.airframe.rotor_time_constant
        self._rotor_gain = 1.0 - math.exp(-self.dt / rotor_tau) if rotor_tau > 0 else 1.0

    def reset(self, rows: np.ndarray, keys: np.ndarray) -> None:
        """New episodes on ``rows`` with their keys: draw the wind, the airframe, the biases
        and the turbulence filters' stationary start."""
        cfg = self.config
        self.keys[rows] = keys
        zero = np.zeros(len(rows), dtype=np.int64)
        u = noise.uniforms(self.keys[rows], zero, noise.WIND_MEAN, 3)
        w = cfg.wind
        speed = w.mean_speed[0] + (w.mean_speed[1] - w.mean_speed[0]) * u[:, 0]
        angle = 2.0 * np.pi * u[:, 1]
        self.mean_wind[rows] = np.stack((speed * np.cos(angle), speed * np.sin(angle),
                                         np.zeros(len(rows))), axis=-1)
        intensity = w.turbulence[0] + (w.turbulence[1] - w.turbulence[0]) * u[:, 2]
        lengths, ratios = w.scales
        self.sigma[rows] = (0.1 * speed * intensity)[:, None] * ratios
        # Taylor's frozen turbulence carried past by the steady wind, as RotorPy's Dryden
        # model does (its speed floored: the process of a near-calm episode is near zero).
        carry = np.maximum(speed, 0.5)
        self.decay[rows] = np.exp(-carry[:, None] * self.dt / lengths)
        # (indices 3-7 of step 0: the first step's innovations take 0-2)
        z = noise.normals(self.keys[rows], zero, noise.TURBULENCE, 8)[:, 3:]
        # The stationary start: x1 ~ N(0, 1), and a second stage of variance 1/2 with
        # covariance 1/2 with the first.
        self.filters[rows] = np.stack((z[:, 0], z[:, 1], 0.5 * z[:, 1] + 0.5 * z[:, 2],
                                       z[:, 3], 0.5 * z[:, 3] + 0.5 * z[:, 4]), axis=-1)
        a = cfg.airframe
        if a.randomised:
            u = noise.uniforms(self.keys[rows], zero, noise.AIRFRAME, 10)

            def draw(bounds, column):
                return bounds[0] + (bounds[1] - bounds[0]) * column

            p = self.params
            self.body.mass[rows] = p.mass * draw(a.mass, u[:, 0])
            self.body.arm_length[rows] = p.arm_length * draw(a.arm_length, u[:, 1])
            self.body.yaw_moment_coef[rows] = p.yaw_moment_coef * draw(a.torque, u[:, 2])
            for k, name in enumerate(('ix', 'iy', 'iz')):
                getattr(self.body, name)[rows] = p.inertia[k] * draw(a.inertia, u[:, 3 + k])
            self.thrust_scale[rows] = draw(a.thrust, u[:, 6:10])
        self.rotors[rows] = self.params.hover_force
        # (indices 12-23 of step 0: the first step's drift takes 0-11)
        self.bias[rows] = self._bias_sigma * noise.normals(self.keys[rows], zero,
                                                           noise.ESTIMATE_BIAS, 24)[:, 12:]

    def wind(self, steps: np.ndarray) -> np.ndarray:
        """The wind (N, 3), NED, m/s, over step ``steps`` (N,) of each episode; advances the
        turbulence filters by one step."""
        out = np.empty((len(self.keys), 3))
        _wind_rows(self.keys, np.asarray(steps, dtype=np.int64), self.decay, self.sigma,
                   self.mean_wind, self.filters, out)
        return out

    def rotor_forces(self, commanded: np.ndarray) -> np.ndarray:
        """The forces (N, 4) the rotors produce over this step for the commanded ones: each
        rotor's thrust scale, then its first-order lag (exact for a command held over the
        step's start)."""
        target = commanded * self.thrust_scale
        self.rotors += self._rotor_gain * (target - self.rotors)
        return self.rotors.copy()

    def estimate(self, x: np.ndarray, steps: np.ndarray,
                 rows: slice | np.ndarray = slice(None)) -> np.ndarray:
        """The state estimate of true packed states ``x`` of ``rows`` at their steps
        ``steps``; advances their biases by one step (a new episode's first one included:
        its draw is then that of its step 0)."""
        a = self._bias_decay
        drift = self._bias_sigma * math.sqrt(1.0 - a * a)
        bias = self.bias[rows]  # a copy for an index array: written back below
        out = np.empty_like(x)
        _estimate_rows(self.keys[rows], np.asarray(steps, dtype=np.int64),
                       np.ascontiguousarray(x, dtype=float), bias, a, drift, self._white, out)
        self.bias[rows] = bias
        return out


# The per-step work of the disturbances, one vehicle at a time: a few dozen NumPy calls on
# (N, 3) arrays cost more than the arithmetic for the single env (bench_env.py).

@numba.njit(cache=True)
def _wind_rows(keys, steps, decay, sigma, mean_wind, filters, out):
    """u: first order. v, w: white noise through 1/(1 + T s) twice; the output
    (√3 x1 + (1 - √3) x2) / √2 is the Dryden filter (1 + √3 T s) / (1 + T s)² of unit
    variance. Longitudinal along the steady wind, lateral across it, vertical down."""
    root3 = math.sqrt(3.0)
    half2 = 1.0 / math.sqrt(2.0)
    gust, white = np.empty(3), np.empty(3)
    for n in range(keys.shape[0]):
        f = filters[n]
        draws = noise._prefix(keys[n], steps[n], noise.TURBULENCE)
        white[0], white[1] = noise._draw_normals(draws, 0)
        white[2] = noise._draw_normals(draws, 1)[0]
        for axis in range(3):
            a = decay[n, axis]
            xi = white[axis]
            if axis == 0:
                f[0] = a * f[0] + math.sqrt(1.0 - a * a) * xi
                gust[0] = sigma[n, 0] * f[0]
            else:
                one, two = 2 * axis - 1, 2 * axis
                f[two] = a * f[two] + (1.0 - a) * f[one]
                f[one] = a * f[one] + math.sqrt(1.0 - a * a) * xi
                gust[axis] = sigma[n, axis] * (root3 * f[one] + (1.0 - root3) * f[two]) * half2
        wx, wy = mean_wind[n, 0], mean_wind[n, 1]
        speed = math.hypot(wx, wy)
        ex, ey = (wx / speed, wy / speed) if speed > 0.0 else (1.0, 0.0)
        out[n, 0] = wx + gust[0] * ex - gust[1] * ey
        out[n, 1] = wy + gust[0] * ey + gust[1] * ex
        out[n, 2] = mean_wind[n, 2] + gust[2]


@numba.njit(cache=True)
def _estimate_rows(keys, steps, x, bias, decay, drift, white, out):
    """Biases advanced a step, then the error (bias + white noise) added: position,
    velocity and rates; the attitude turned by the small rotation of its three."""
    error = np.empty(12)
    for n in range(keys.shape[0]):
        walk = noise._prefix(keys[n], steps[n], noise.ESTIMATE_BIAS)
        jitter = noise._prefix(keys[n], steps[n], noise.ESTIMATE_NOISE)
        for i in range(0, 12, 2):
            w0, w1 = noise._draw_normals(walk, i >> 1)
            j0, j1 = noise._draw_normals(jitter, i >> 1)
            bias[n, i] = decay * bias[n, i] + drift[i] * w0
            bias[n, i + 1] = decay * bias[n, i + 1] + drift[i + 1] * w1
            error[i] = bias[n, i] + white[i] * j0
            error[i + 1] = bias[n, i + 1] + white[i + 1] * j1
        for i in range(13):
            out[n, i] = x[n, i]
        for i in range(3):
            out[n, i] += error[i]
            out[n, 7 + i] += error[3 + i]
            out[n, 10 + i] += error[9 + i]
        hx, hy, hz = 0.5 * error[6], 0.5 * error[7], 0.5 * error[8]
        angle = math.sqrt(hx * hx + hy * hy + hz * hz)
        scale = math.sin(angle) / angle if angle > 0.0 else 1.0
        tw, tx, ty, tz = math.cos(angle), scale * hx, scale * hy, scale * hz
        w, qx, qy, qz = x[n, 3], x[n, 4], x[n, 5], x[n, 6]
        rw = w * tw - qx * tx - qy * ty - qz * tz
        rx = w * tx + qx * tw + qy * tz - qz * ty
        ry = w * ty - qx * tz + qy * tw + qz * tx
        rz = w * tz + qx * ty - qy * tx + qz * tw
        norm = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        out[n, 3], out[n, 4], out[n, 5], out[n, 6] = rw / norm, rx / norm, ry / norm, rz / norm


def noisy_ranges(ranges: np.ndarray, keys: np.ndarray, steps: np.ndarray,
                 config: LidarNoise, max_range: float) -> np.ndarray:
    """What the rangefinder reports for true ranges (N, H, W) of rows keyed ``keys`` (N,) at
    steps ``steps`` (N,): dropped rays read ``max_range``, spurious ones a uniform fraction of
    their range, returns their range plus Gaussian noise, within [0, max_range]."""
    n = len(ranges)
    true = np.ascontiguousarray(ranges, dtype=float).reshape(n, -1)
    out = np.empty(true.shape, dtype=np.float32)
    _noisy_rows(true, np.asarray(keys, dtype=np.uint64), np.asarray(steps, dtype=np.int64),
                config.range_sigma, config.dropout, config.spurious, max_range, out)
    return out.reshape(ranges.shape)


@numba.njit(cache=True)
def _noisy_rows(true, keys, steps, sigma, dropout, spurious, max_range, out):
    """Returns first: each ray below the maximum range plus its normal. Then the rays that
    read something else (dropped with p_d, else spurious with p_s: p = p_d + p_s (1 - p_d)
    each, independently) by skipping from one to the next with geometric gaps of parameter p:
    a few draws a scan instead of one per ray. Draws 3j, 3j + 1 and 3j + 2 of the fate stream
    are the gap before the j-th such ray, which of the two it is and a spurious fraction."""
    count = true.shape[1]
    p = dropout + spurious * (1.0 - dropout)
    log_q = math.log1p(-p) if p < 1.0 else -math.inf
    for n in range(true.shape[0]):
        jitter = noise._prefix(keys[n], steps[n], noise.LIDAR_RANGE)
        for i in range(0, count, 2):  # a pair of rays shares a hash (noise._draw_normals)
            pair = i + 1 < count
            first, second = true[n, i], true[n, i + 1] if pair else max_range
            if sigma > 0.0 and (first < max_range or second < max_range):
                z0, z1 = noise._draw_normals(jitter, i >> 1)
                if first < max_range:
                    first = min(max(first + sigma * z0, 0.0), max_range)
                if second < max_range:
                    second = min(max(second + sigma * z1, 0.0), max_range)
            out[n, i] = first
            if pair:
                out[n, i + 1] = second
        if p <= 0.0:
            continue
        fate = noise._prefix(keys[n], steps[n], noise.LIDAR_FATE)
        i, j = -1, 0
        while True:
            # The gap as a float until it is known to be short (an int64 would overflow).
            gap = math.log(noise._draw_uniform(fate, 3 * j)) / log_q
            if i + 1 + gap >= count:
                break
            i += 1 + int(gap)
            if noise._draw_uniform(fate, 3 * j + 1) * p < dropout:
                out[n, i] = max_range
            else:
                out[n, i] = true[n, i] * noise._draw_uniform(fate, 3 * j + 2)
            j += 1
