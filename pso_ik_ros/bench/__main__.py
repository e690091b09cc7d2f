"""python -m pso_ik_ros.bench: the same as pso-ik-bench (:func:`.cli.main`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
