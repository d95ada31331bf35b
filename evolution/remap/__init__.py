"""Carrying what was learned across a change: genomes mapped onto an edited body or variant.

* :mod:`.network` — one network genome mapped onto another body's network;
* :mod:`.population` — the first population of a fork.
"""
