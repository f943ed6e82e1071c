import sys

from spinbot.cli import main

sys.exit(main())
