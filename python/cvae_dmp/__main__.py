"""``python -m cvae_dmp`` runs the ``cvae-dmp`` command line."""

import sys

from cvae_dmp.cli import main

sys.exit(main())
