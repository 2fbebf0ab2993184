"""`python -m benchmark.check --serve`: the fresh process of `benchmark.check.fresh`."""

import sys

from benchmark.check.fresh import serve
from benchmark.check.settings import EXIT_BAD_INPUT

if __name__ == "__main__":
    sys.exit(serve() if sys.argv[1:] == ["--serve"] else EXIT_BAD_INPUT)
