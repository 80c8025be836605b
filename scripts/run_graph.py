"""`python scripts/run_graph.py GRAPH [name:=value ...]`: the ``run_graph`` launcher of gesture_bringup.

The same as the ``run_graph`` console script (``source scripts/env.sh`` puts it on PATH); see
``gesture_bringup.run_graph``.
"""

import sys

from gesture_bringup.run_graph import main

if __name__ == "__main__":
    sys.exit(main())
