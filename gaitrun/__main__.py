import sys

from gaitrun.cli import main

sys.exit(main())
