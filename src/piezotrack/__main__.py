import sys

from piezotrack.cli import main

sys.exit(main())
