"""Live and recorded mission viewing in a browser (`namo-bt view`, `namo-bt run --view`).

:mod:`store` holds one mission's snapshot records, :mod:`sources` fills it (a tree.jsonl, a run directory
or a live mission on Zenoh), :mod:`server` serves the page in ``static/`` and the log API, :mod:`events`
derives the timeline and :mod:`attach` hooks all this into a running mission.
"""
