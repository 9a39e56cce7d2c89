"""``python -m warp_sph``: see :mod:`warp_sph.cli`."""

import sys

from warp_sph.cli import main

sys.exit(main())
