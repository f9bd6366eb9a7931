"""`python -m orncbf_cli ARGS...` runs `orncbf ARGS...` (what subprocesses and tests start)."""

import sys

from orncbf_cli.main import main

sys.exit(main())
