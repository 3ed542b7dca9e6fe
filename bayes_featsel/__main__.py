"""``python -m bayes_featsel``: the command line of :mod:`bayes_featsel.cli`."""

import sys

from bayes_featsel.cli import main

sys.exit(main())
