"""python -m pso_ik_ros.bench.peers: the same as pso-ik-bench peers (:func:`.main`)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
