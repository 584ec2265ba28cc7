"""`python -m benchmarks [--quick] [--only ROW...] [--gpu] [--smoke]`: see benchmarks/run.py."""

import sys

from benchmarks.run import main

if __name__ == "__main__":
    sys.exit(main())
