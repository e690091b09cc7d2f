"""python -m pso_ik_ros.bench.latency: the same as pso-ik-latency (:func:`.main`); the bench
starts its echo servers this way (``echo-server ...``)."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
