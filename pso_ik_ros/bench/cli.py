"""pso-ik-bench: ``pso-ik-bench [ARGS]`` runs the paper tables (:mod:`.paper`),
``pso-ik-bench peers ...`` the peer comparison (:mod:`.peers`), ``pso-ik-bench paths ...`` the
Path bench (:mod:`.paths`), ``pso-ik-bench modes ...`` the redundancy modes (:mod:`.modes`),
``pso-ik-bench collision`` the distance kernel against coal (:mod:`.collision`),
``pso-ik-bench avoidance`` collision avoidance off against on (:mod:`.avoidance`),
``pso-ik-bench loop ...`` the robot in the loop through the node over DDS (:mod:`.loop`),
``pso-ik-bench tolerances ...`` semi-constrained goals against TRAC-IK and ik_LM
(:mod:`.tolerances`), ``pso-ik-bench dual ...`` the 15-DOF SDA20D against placo and the per-arm
workaround (:mod:`.dual`), ``pso-ik-bench viewer`` the browser viewer's cost
(:mod:`.viewer`)."""
from __future__ import annotations

import sys


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "peers":              # pso-ik-bench peers ...: bench/peers/
        from . import peers
        return peers.main(argv[1:])
    if argv and argv[0] == "paths":              # pso-ik-bench paths ...: bench/paths/
        from . import paths
        return paths.main(argv[1:])
    if argv and argv[0] == "collision":          # pso-ik-bench collision: bench/collision.py
        from . import collision
        return collision.main(argv[1:])
    if argv and argv[0] == "avoidance":          # pso-ik-bench avoidance: bench/avoidance.py
        from . import avoidance
        return avoidance.main(argv[1:])
    if argv and argv[0] == "modes":              # pso-ik-bench modes ...: bench/modes.py
        from . import modes
        return modes.main(argv[1:])
    if argv and argv[0] == "loop":               # pso-ik-bench loop ...: bench/loop/
        from . import loop
        return loop.main(argv[1:])
    if argv and argv[0] == "tolerances":         # pso-ik-bench tolerances ...: bench/tolerances/
        from . import tolerances
        return tolerances.main(argv[1:])
    if argv and argv[0] == "viewer":             # pso-ik-bench viewer: bench/viewer.py
        from . import viewer
        return viewer.main(argv[1:])
    if argv and argv[0] == "breakdown":          # pso-ik-bench breakdown: bench/breakdown/
        from . import breakdown
        return breakdown.main(argv[1:])
    if argv and argv[0] == "dual":               # pso-ik-bench dual ...: bench/dual/
        from . import dual
        return dual.main(argv[1:])
    from . import paper
    return paper.main(argv)


if __name__ == "__main__":
    sys.exit(main())
