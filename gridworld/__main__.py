import sys

from gridworld.cli import main

sys.exit(main())
