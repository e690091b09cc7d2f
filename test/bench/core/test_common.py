"""What the benches share (pso_ik_ros/bench/common.py): the name lists of their command lines,
the median of finite values, and the median time of repeated calls."""
import argparse
import math

import pytest

from pso_ik_ros.bench import common


def parser():
    return argparse.ArgumentParser(prog="pso-ik-bench test")


def test_names_keeps_the_order_and_refuses_unknown_ones(capsys):
    known = ("sia20d", "sda20d")
    assert common.names(parser(), "robot", "sda20d,,sia20d", known) == ["sda20d", "sia20d"]
    assert common.names(parser(), "robot", "", known) == []
    with pytest.raises(SystemExit) as exit_:
        common.names(parser(), "robot", "sia20d,ur5,x", known)
    assert exit_.value.code == 2
    assert "unknown robot ur5, x; choose from sia20d, sda20d" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        common.names(parser(), "robot", ",", known, required=True)
    assert "unknown robot ; choose from sia20d, sda20d" in capsys.readouterr().err


def test_finite_median_leaves_out_none_and_nan():
    assert common.finite_median([3.0, None, 1.0, math.nan, 2.0, 10.0]) == 2.5
    assert common.finite_median([math.inf, 1.0]) == 1.0
    assert math.isnan(common.finite_median([None, math.nan]))
    assert math.isnan(common.finite_median([]))


def test_median_time_is_the_median_of_the_calls(monkeypatch):
    clock = [0.0]
    durations = iter([5.0, 1.0, 3.0, 100.0, 2.0])       # [s] of each call, on a fake clock

    def call():
        clock[0] += next(durations)
    monkeypatch.setattr(common.time, "perf_counter", lambda: clock[0])
    assert common.median_time(call, 5) == 3.0


def test_tail_keeps_the_last_lines():
    assert common.tail("a\nb\nc\n", 2) == "b\nc"
    assert common.tail("a", 5) == "a"
