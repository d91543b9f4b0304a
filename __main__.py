"""`python -m pushlab` is `pushlab`."""

import sys

from .app.cli import main

sys.exit(main())
