"""`python -m benchmarks [--quick] [--only ROW...] [--gpu] [--smoke]`: see benchmarks/run.py."""

import sys

from benchmarks.run import main

sys.exit(main())
