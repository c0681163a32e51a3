"""Input backends: what ``collector`` reads (``base.py``: the protocol and the registry)."""
