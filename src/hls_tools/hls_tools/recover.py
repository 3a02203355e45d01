"""``hls recover BAG [BAG ...]``: make a bag left by a killed run or a full disk readable.

A recorder killed with SIGKILL (or a run whose disk filled even for the bag's close) leaves
the MCAP file without its summary and no ``metadata.yaml``; readers, ``hls report`` among
them, refuse it. :func:`hls_tools.bag.recover_bag` keeps every complete chunk and writes a
complete bag in its place; the damaged file stays beside it as ``<name>.mcap.killed`` unless
``--discard-original``. A bag that is complete already is left as it is. ``hls report``
then says the bag was recovered (its metadata records how much).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from .bag import BagError, recover_bag

__all__ = ["main"]


def main(argv: Optional[List[str]] = None) -> int:
    """``hls recover``; returns 0, or 2 with the reason on stderr."""
    parser = argparse.ArgumentParser(prog="hls recover", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="bag directories")
    parser.add_argument(
        "--discard-original",
        action="store_true",
        help="delete the damaged MCAP file instead of keeping it as .mcap.killed",
    )
    args = parser.parse_args(argv)
    status = 0
    for bag in args.bags:
        try:
            report = recover_bag(bag, keep_original=not args.discard_original)
        except BagError as exc:
            print(f"hls recover: {exc}", file=sys.stderr)
            status = 2
            continue
        except OSError as exc:
            print(
                f"hls recover: {bag}: {exc.strerror} while writing the rebuilt bag beside it "
                f"(it needs about the bag's size again); free some space, or copy the bag to "
                "another disk and recover the copy",
                file=sys.stderr,
            )
            status = 2
            continue
        if report.was_complete:
            print(f"{bag}: complete already (it has its metadata.yaml); left as it is")
            continue
        kept = f"; the damaged file is kept as {report.original}" if report.original else ""
        print(
            f"{bag}: recovered {report.messages} messages on {len(report.message_counts)} topics "
            f"from {report.chunks} complete chunks; {report.discarded_bytes} bytes of an "
            f"unfinished chunk dropped{kept}"
        )
    return status


if __name__ == "__main__":
    sys.exit(main())
