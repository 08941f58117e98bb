#!/usr/bin/env python3
"""The benchmark: commserver against a bare relay (same as ``commserver bench``)."""

import sys

from commserver.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
