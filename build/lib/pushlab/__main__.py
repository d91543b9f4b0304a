"""`python -m pushlab` is `pushlab`."""

import sys

from pushlab.app.cli import main

sys.exit(main())
