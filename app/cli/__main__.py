"""``python -m app.cli``: the same as the ``evolab`` command."""

import sys

from .main import main

sys.exit(main())
