"""python -m pso_ik_ros.bench.stress: the same as pso-ik-stress."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
