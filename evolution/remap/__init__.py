"""Carrying what was learned across a change: genomes mapped onto an edited body or variant.

* :mod:`.network` — one network genome mapped onto another body's network;
* :mod:`.cpg` — a cpg or hybrid genome (a gait, §8.6.4) mapped onto another body;
* :mod:`.plan` — the map of any variant (one of the two above);
* :mod:`.population` — the first population of a fork.
"""
