"""``python -m cageloop`` runs the command line."""

import sys

from .cli.interrupt import install

install()  # before the heavy imports: a Ctrl-C during start-up ends the command too

from .cli.main import main  # noqa: E402

sys.exit(main())
