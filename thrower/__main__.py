import sys

from thrower.cli import main

sys.exit(main())
