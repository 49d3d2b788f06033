"""Entry point for ``python -m reflexgait``."""

import sys

from reflexgait.cli import main

sys.exit(main())
