import sys

from pilepick.cli import main

sys.exit(main())
