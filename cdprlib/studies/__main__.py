"""``python -m cdprlib.studies``: run the toy study (:mod:`cdprlib.studies.toy`)."""

import sys

from cdprlib.studies.toy import main

sys.exit(main())
