"""reindex: rewrite a bag cut short (its recorder killed, the disk full) for every reader.

    reindex BAG

A bag whose recording did not close has a last file with no MCAP summary, so seeking readers
(the ``mcap`` package's, rosbags, rosbag2) find nothing in it, and its ``metadata.yaml`` lags.
This rewrites each such file with every schema, channel and message of its complete chunks and
a summary, and ``metadata.yaml`` with what the bag's files hold; a cut file stays beside its
rewrite as ``<file>.cut`` (the last file of a split bag cut before its first message is only
set aside so). A complete bag is left as it is (but for a ``metadata.yaml`` that
disagrees with its files). Exit code 0, or 2 with the reason.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from quad_sim.ros import bag


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='reindex', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag folder or .mcap file')
    args = parser.parse_args(argv)
    try:
        contents, cuts = bag.reindex(args.bag)
    except (FileNotFoundError, ValueError, OSError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not cuts:
        print(f'{args.bag} is complete ({len(contents.records)} messages): nothing to rewrite')
    else:
        print(f'{args.bag}: {len(contents.records)} messages of {len(contents.channels)} '
              f'topics; {len(cuts)} cut file(s) rewritten with a summary (or set aside, where '
              f'one held nothing) and metadata.yaml with what the files hold; the cut files '
              f'are kept as {", ".join(c.name for c in cuts)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
