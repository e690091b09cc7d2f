"""python -m pso_ik_ros.bench.loop: the same as pso-ik-bench loop (:func:`.main`)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
