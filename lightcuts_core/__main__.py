import sys

from .cli import main

if __name__ == "__main__":  # (not in the worker processes that import it: multiprocessing's spawn)
    sys.exit(main())
