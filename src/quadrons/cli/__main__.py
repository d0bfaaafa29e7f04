"""``python -m quadrons.cli``: the ``quadrons`` command."""

import sys

from . import main

sys.exit(main())
