"""python -m pso_ik_ros.bench.paths: the same as pso-ik-bench paths (:func:`.main`)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
