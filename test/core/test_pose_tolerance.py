"""PoseTolerance, the region about a target (issue 23): its fields, and each bad one refused by
name."""
from __future__ import annotations

import math

import pytest

from pso_ik_ros.core.pose_tolerance import EXACT, PoseTolerance


def test_the_default_is_the_fixed_pose():
    assert EXACT.exact and PoseTolerance() == EXACT
    assert not EXACT.spin_free and not EXACT.position_free and not EXACT.orientation_free
    assert not PoseTolerance(position=(1e-3, 0, 0)).exact


def test_free_spin_and_the_special_cases():
    spin = PoseTolerance.free_spin(0.001)
    assert spin.position == (0.001,) * 3 and spin.rotation == (0.0, 0.0, math.pi)
    assert spin.spin_free and not spin.orientation_free
    assert PoseTolerance(cone=0.1).spin_free
    assert PoseTolerance(rotation=(math.pi,) * 3).orientation_free      # position-only
    assert PoseTolerance(cone=math.pi).orientation_free
    assert PoseTolerance(position=(math.inf,) * 3).position_free        # orientation-only
    assert PoseTolerance(rotation=(0, 0, 7.0)).rotation[2] == math.pi   # beyond pi: free


@pytest.mark.parametrize("fields, named", [
    (dict(position=(-1e-3, 0, 0)), "position.x"),
    (dict(position=(0, math.nan, 0)), "position.y"),
    (dict(rotation=(0, 0, -0.1)), "rotation.z"),
    (dict(rotation=(math.nan, 0, 0)), "rotation.x"),
    (dict(cone=-0.1), "cone"),
    (dict(cone=math.pi + 0.01), "cone"),
    (dict(cone=math.nan), "cone"),
    (dict(cone="wide"), "cone"),
    (dict(cone=0.1, rotation=(0, 0, 0.2)), "not both"),
    (dict(position=(1, 2)), "position must be 3 numbers"),
    (dict(rotation="xyz"), "rotation must be 3 numbers"),
    (dict(position=(math.inf,) * 3, rotation=(math.pi,) * 3), "nothing is fixed"),
    (dict(position=(math.inf,) * 3, cone=math.pi), "nothing is fixed"),
])
def test_bad_tolerances_are_refused_by_name(fields, named):
    with pytest.raises(ValueError, match="PoseTolerance") as error:
        PoseTolerance(**fields)
    assert named in str(error.value)
