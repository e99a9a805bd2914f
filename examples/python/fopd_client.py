"""Round trip against the fopd daemon with the client of the fop package (``fop.daemon``).

    pip install "./crates/fop-py[daemon]"
    python examples/python/fopd_client.py --service fopd --check

The client itself (the ctypes mirror of the wire layout in ``crates/fopd/src/msg.rs``, with
shape checks, a context manager and unregister on close) lives in
``crates/fop-py/python/fop/daemon.py``; this script runs its ``--check`` round trip:
register a grasp, solve 50 wrenches, verify force balance, friction cones and the certified
bound, and check that a garbage request is rejected with the contact and field named.
"""

import sys

from fop.daemon import main

if __name__ == "__main__":
    sys.exit(main())
