"""``python -m gptd3.core.config [params.yaml]``: validate the file in every profile (see :func:`main`)."""

import sys

from gptd3.core.config.loader import main

if __name__ == "__main__":
    sys.exit(main())
