"""Evaluation sharded across a Ray cluster: each job's episodes split among the workers, each
shard a batched simulator of its own, the shards joined into the job's flight.

Ray is an optional extra (``pip install 'quad_train[ray]'``): nothing but this module and
:mod:`quad_train.sweep` imports it. Without an address the jobs run on a local Ray on this
machine, bound to the loopback only; with one (``HOST:PORT`` of a head started with ``ray
start --head``, this process on a node of that cluster) they join that cluster, whose workers
need only the packages installed: a policy travels as its files.

A shard flies exactly what the same episodes fly in one process (an episode's noise is keyed by
its layout, not by its place in a batch), so a sharded evaluation gives the local one's
numbers to the last digit (tested).
"""

from __future__ import annotations

import os
import socket
import sys
import tempfile
import time
from collections.abc import Iterator
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

from quad_sim.controllers import BASELINE
from quad_train.evaluate import BLOCK
from quad_train.evaluate import Flight
from quad_train.evaluate import Job
from quad_train.evaluate import Runner
from quad_train.evaluate import fly

EXTRA = "pip install 'quad_train[ray]'"
"""What installs Ray (from a checkout: pip install 'ros_ws/src/quad_train[ray]')."""
CONNECT_TIMEOUT_S = 5.0


def import_ray():
    """The ray module, or an error that names the extra which installs it."""
    try:
        import ray
    except ImportError as err:
        raise ModuleNotFoundError(
            f'this job runs on Ray, which is not installed ({err}): {EXTRA}') from err
    return ray


def parse_address(address: str) -> tuple[str, int]:
    """``HOST:PORT`` of a Ray head (its GCS port, 6379 unless ``ray start --port`` said)."""
    if '://' in address:
        raise ValueError(f'{address!r}: Ray Client addresses (ray://) are not supported; run '
                         'on a node of the cluster and give its head as HOST:PORT')
    host, sep, port = address.rpartition(':')
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"a Ray address is HOST:PORT (the head's `ray start --head --port`), "
                         f'got {address!r}')
    return host.strip('[]'), int(port)


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raises ConnectionError, at once, where nothing listens at ``address`` (ray.init would
    retry for a minute before it said so)."""
    host, port = parse_address(address)
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as err:
        raise ConnectionError(
            f'no Ray cluster at {address} ({err}); start one with `ray start --head '
            f'--port {port}` there, or leave the address out for a local Ray') from err


@contextmanager
def connected(address: str | None = None, workers: int | None = None):
    """Ray, for the duration: the cluster at ``address`` (this process must run on one of its
    nodes), or a local one on this machine with ``workers`` CPUs (default: all of them)."""
    if workers is not None and workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    if address:
        check_reachable(address)
    # Ray's single-machine mode binds every server to 127.0.0.1. Its helper processes read
    # it from the environment; this process's Ray read it when first imported, so its flag
    # is set for the session too (ray may have been imported in either mode before).
    single = {} if address else {'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER': '0'}
    saved = {k: os.environ.get(k) for k in ('RAY_USAGE_STATS_ENABLED', *single)}
    os.environ.update({'RAY_USAGE_STATS_ENABLED': '0', **single})
    try:
        ray = import_ray()
        from ray._private import ray_constants

        cluster_mode = ray_constants.ENABLE_RAY_CLUSTER
        ray_constants.ENABLE_RAY_CLUSTER = bool(address)
        try:
            if address:
                ray.init(address=address, logging_level='WARNING', log_to_driver=False)
            else:  # 'local': never the cluster a RAY_ADDRESS names
                ray.init(address='local', num_cpus=workers, include_dashboard=False,
                         logging_level='WARNING', log_to_driver=False)
            yield ray
        finally:
            ray.shutdown()
            ray_constants.ENABLE_RAY_CLUSTER = cluster_mode
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def policy_files(name: str) -> dict[str, bytes] | None:
    """The files a worker needs to fly controller ``name``, by the names that make them a
    policy folder (None: the baseline, which needs none)."""
    if name == BASELINE:
        return None
    from quad_policy.files import find_policy

    files = find_policy(name)
    out = {'model.zip': files.model.read_bytes(), 'sim.yaml': files.flight_config.read_bytes()}
    if files.normalization is not None:
        out['model_vecnormalize.pkl'] = files.normalization.read_bytes()
    return out


def fly_shard(files: dict[str, bytes] | None, job: Job, episodes: range) -> Flight:
    """One shard, on a worker: the controller rebuilt from its files, one torch thread."""
    from quad_sim.controllers import load_controller

    with tempfile.TemporaryDirectory(prefix='quad_policy_') as folder:
        name = BASELINE
        if files is not None:
            for file, data in files.items():
                (Path(folder) / file).write_bytes(data)
            name = folder
        controller, config = load_controller(name, job.config, threads=1)
    return fly(controller, job.scenario, episodes, job.seed, config)


def shards(episodes: int, count: int) -> list[range]:
    """``episodes`` split into at most ``count`` consecutive ranges that start at multiples of
    :data:`~quad_train.evaluate.BLOCK` (each episode then flies as it does in one batch)."""
    blocks = -(-episodes // BLOCK)
    count = max(1, min(count, blocks))
    size, extra = divmod(blocks, count)
    edges = [min(episodes, (k * size + min(k, extra)) * BLOCK) for k in range(count + 1)]
    return [range(a, b) for a, b in zip(edges[:-1], edges[1:])]


def ray_runner(ray) -> Runner:
    """A :data:`~quad_train.evaluate.Runner` on the connected cluster: every job split into
    one shard per CPU of the cluster (at block edges), all submitted at once."""
    per_job = max(1, int(ray.cluster_resources().get('CPU', 1)))
    remote = ray.remote(num_cpus=1)(fly_shard)

    def run(jobs: Sequence[Job], progress: bool = False) -> Iterator[Flight]:
        bundles = {name: ray.put(policy_files(name)) for name in {j.controller for j in jobs}}
        pending = [[remote.remote(bundles[job.controller], job, part)
                    for part in shards(job.episodes, per_job)] for job in jobs]
        total, done, start = sum(map(len, pending)), 0, time.perf_counter()
        for job, refs in zip(jobs, pending):
            parts = []
            for ref in refs:
                parts.append(ray.get(ref))
                done += 1
                if progress:
                    print(f'  {job.scenario.name} ({job.controller}): shard {len(parts)} of '
                          f'{len(refs)}, {done} of {total} in all, '
                          f'{time.perf_counter() - start:.0f} s', file=sys.stderr)
            yield Flight.join(parts)

    return run

