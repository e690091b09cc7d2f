"""python -m pso_ik_ros.bench.tolerances: the same as pso-ik-bench tolerances (:func:`.main`)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
