"""`python -m when2ask_manip.cli`: the same as the `when2ask-manip` command."""

import sys

from when2ask_manip.cli.main import main

sys.exit(main())
