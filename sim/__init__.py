"""Bodies and physics: parse a body file, build its DART world, step episodes.

Knows nothing of evolution (data flows bodies/ -> sim/ -> evolution/ -> app/).
"""
