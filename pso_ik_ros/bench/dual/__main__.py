"""python -m pso_ik_ros.bench.dual: the same as pso-ik-bench dual (:func:`.main`)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
