"""`python -m bifurc ...` is the `bifurc` command."""
import sys

from .cli import main

sys.exit(main())
