"""``python -m warp_sph``: see :mod:`warp_sph.cli`."""

import sys

from warp_sph.cli import main
from warp_sph.mpi import guarded, launched_size

sys.exit(guarded(main) if launched_size() > 1 else main())
