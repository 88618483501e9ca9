"""Random draws keyed by (episode, step, stream, index), not by a generator's history.

Every disturbance of docs/model.md §13 draws its numbers here: a counter-based generator
(SplitMix64's finaliser over the key) gives the same draw for the same episode, step and
purpose whichever process asks, in whatever order, so the twin's sim and LIDAR nodes draw
exactly what the env draws for the same layout. An episode's key is a hash of its layout
(:func:`episode_key`): drawing it takes nothing from the scenario generators, whose layouts
stay what they were without disturbances.
"""

from __future__ import annotations

import hashlib
import math

import numba
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_STEP = np.uint64(0xD1B54A32D192ED03)
_STREAM = np.uint64(0xAEF17502108EF2D9)
_INDEX = np.uint64(0x94D049BB133111EB)

# Streams: one per purpose, so that no two disturbances share a draw.
WIND_MEAN = 1
TURBULENCE = 2
AIRFRAME = 3
ESTIMATE_BIAS = 4
ESTIMATE_NOISE = 5
LIDAR_RANGE = 6
LIDAR_FATE = 7


def episode_key(start_position: np.ndarray, waypoints: np.ndarray) -> np.uint64:
    """The key of an episode: a hash of its start position and waypoints (float64 bytes)."""
    data = (np.ascontiguousarray(start_position, dtype=np.float64).tobytes()
            + np.ascontiguousarray(waypoints, dtype=np.float64).tobytes())
    return np.uint64(int.from_bytes(hashlib.blake2b(data, digest_size=8).digest(), 'little'))


@numba.njit(cache=True)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def _prefix(key, step, stream):
    """The hash of (key, step, stream), which every index of that stream's draws extends."""
    z = _mix(key + _GOLDEN)
    z = _mix(z ^ (np.uint64(step) * _STEP))
    return _mix(z ^ (np.uint64(stream) * _STREAM))


@numba.njit(cache=True)
def _draw_uniform(prefix, index):
    """The uniform draw in (0, 1) of ``index`` of a stream's :func:`_prefix`."""
    z = _mix(prefix ^ (np.uint64(index) * _INDEX))
    return ((z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def _draw_normals(prefix, pair):
    """The standard normal draws ``2 pair`` and ``2 pair + 1``: Box-Muller's two on the
    32-bit halves of one hash (the tail ends at sqrt(2 ln 2^32) = 6.7 sigma)."""
    z = _mix(prefix ^ (np.uint64(pair) * _INDEX))
    u1 = ((z >> np.uint64(32)) + 0.5) * (1.0 / 4294967296.0)
    u2 = ((z & np.uint64(0xFFFFFFFF)) + 0.5) * (1.0 / 4294967296.0)
    radius = math.sqrt(-2.0 * math.log(u1))
    angle = 2.0 * math.pi * u2
    return radius * math.cos(angle), radius * math.sin(angle)


@numba.njit(cache=True)
def uniforms(keys, steps, stream, count):
    """(N, count) uniform draws in (0, 1): row n keyed by ``keys[n]`` (uint64) at ``steps[n]``."""
    out = np.empty((keys.shape[0], count))
    for n in range(keys.shape[0]):
        prefix = _prefix(keys[n], steps[n], stream)
        for i in range(count):
            out[n, i] = _draw_uniform(prefix, i)
    return out


@numba.njit(cache=True)
def normals(keys, steps, stream, count):
    """(N, count) standard normal draws: row n keyed by ``keys[n]`` (uint64) at ``steps[n]``."""
    out = np.empty((keys.shape[0], count))
    for n in range(keys.shape[0]):
        prefix = _prefix(keys[n], steps[n], stream)
        for i in range(0, count, 2):
            first, second = _draw_normals(prefix, i >> 1)
            out[n, i] = first
            if i + 1 < count:
                out[n, i + 1] = second
    return out
