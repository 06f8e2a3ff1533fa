"""`python -m swerve`: the `swerve` command. The package `swerve` is the repository's top
folder (pyproject: package-dir "swerve" = "."), so this file sits beside its __init__.py."""

import sys

from swerve.services.cli import main

sys.exit(main())
