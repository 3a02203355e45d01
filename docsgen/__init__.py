"""Pages of the docs site generated from the code when ``mkdocs build`` runs (``make docs``).

Nothing on these pages is typed by hand: the node reference comes from the nodes themselves
(their parameter descriptors, publishers, subscriptions and services, read from instances
built in a child process) and their packages' ``config/*.yaml``; the message reference from
``src/hls_interfaces``; the benchmarks page from ``runs/bench/bench.json``; the changelog
from ``CHANGELOG.md``. :mod:`docsgen.hooks` adds them to the site as MkDocs hooks.
"""
