"""The ``evolab`` command line: argument parsing, the commands, and ``serve``, the
composition root that wires the lab, the web API and the viewer together."""
