"""Run a command beside a Ray cluster of several nodes on this machine, reachable on the
loopback only: the cluster tests and scripts/bench_scale.py run in one.

    python scripts/loopback_cluster.py --nodes 2 -- quad_train evaluate --ray 127.0.0.1:6379 ...

Ray binds its servers to the node's routable address and refuses a multi-node cluster on
127.0.0.1, so the cluster and the command run in a network namespace of their own whose only
interface is the loopback (``unshare``; no root needed where user namespaces are allowed),
and in a PID namespace of their own, so that every process the cluster started ends with the
command, whatever way it ends. The command sees ``RAY_ADDRESS`` (the head, 127.0.0.1:PORT).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

# The ray command beside this Python (a venv's), else the one on the PATH.
RAY = (str(Path(sys.executable).with_name('ray'))
       if Path(sys.executable).with_name('ray').is_file() else shutil.which('ray') or 'ray')


def usable() -> str | None:
    """None where this machine can make the namespaces, else why not."""
    if shutil.which('unshare') is None or shutil.which('ip') is None:
        return 'needs unshare (util-linux) and ip (iproute2)'
    if shutil.which(RAY) is None:
        return "needs Ray's command line (pip install 'quad_train[ray]')"
    probe = subprocess.run(['unshare', '--net', '--pid', '--fork', '--map-root-user',
                            '--mount-proc', 'true'], capture_output=True, text=True)
    return None if probe.returncode == 0 else f'unshare refused: {probe.stderr.strip()}'


def _ray(*args: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != 'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'}
    subprocess.run([RAY, *args], check=True, stdout=subprocess.DEVNULL,
                   env={**env, 'RAY_USAGE_STATS_ENABLED': '0'})


def _wait_for_nodes(address: str, nodes: int, timeout: float = 120.0) -> None:
    code = ('import ray, sys; ray.init(address=sys.argv[1], logging_level="ERROR"); '
            'print(len([n for n in ray.nodes() if n["Alive"]]))')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = subprocess.run([sys.executable, '-c', code, address], capture_output=True,
                             text=True)
        if out.returncode == 0 and out.stdout.strip() == str(nodes):
            return
        time.sleep(1.0)
    raise TimeoutError(f'the cluster at {address} did not reach {nodes} nodes in {timeout} s')


def inside(args: argparse.Namespace) -> int:
    """In the namespaces: the loopback up, the nodes started, the command run."""
    subprocess.run(['ip', 'link', 'set', 'lo', 'up'], check=True)
    address = f'127.0.0.1:{args.port}'
    # A small object store: shards return arrays of tens of MB, and /dev/shm may be small
    # (Docker gives a container 64 MB).
    common = ['--num-cpus', str(args.cpus_per_node), '--object-store-memory', str(10**9),
              '--disable-usage-stats']
    _ray('start', '--head', '--node-ip-address', '127.0.0.1', '--port', str(args.port),
         '--include-dashboard', 'false', *common)
    for _ in range(args.nodes - 1):
        _ray('start', '--address', address, *common)
    _wait_for_nodes(address, args.nodes)
    print(f'loopback cluster: {args.nodes} nodes of {args.cpus_per_node} CPU(s) at {address}',
          file=sys.stderr, flush=True)
    try:
        return subprocess.run(args.command, env={**os.environ, 'RAY_ADDRESS': address}).returncode
    finally:
        subprocess.run([RAY, 'stop', '--force'], capture_output=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--nodes', type=int, default=2, help='Ray nodes (default 2)')
    parser.add_argument('--cpus-per-node', type=int, default=1, help='CPUs each (default 1)')
    parser.add_argument('--port', type=int, default=6379, help="the head's port")
    parser.add_argument('--inside', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('command', nargs=argparse.REMAINDER,
                        help='the command to run, after --')
    args = parser.parse_args(argv)
    args.command = args.command[1:] if args.command[:1] == ['--'] else args.command
    if not args.command or args.nodes < 1 or args.cpus_per_node < 1:
        parser.error('give --nodes >= 1, --cpus-per-node >= 1 and a command after --')
    if args.inside:
        return inside(args)
    why = usable()
    if why is not None:
        print(f'error: a loopback cluster {why}', file=sys.stderr)
        return 2
    return subprocess.run(['unshare', '--net', '--pid', '--fork', '--map-root-user',
                           '--mount-proc', sys.executable, __file__, '--inside',
                           *(argv if argv is not None else sys.argv[1:])]).returncode


if __name__ == '__main__':
    sys.exit(main())
