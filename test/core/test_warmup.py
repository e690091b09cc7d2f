"""The staged warm-up: the stages cover what serving runs, progress is told, the background
handle reports readiness and errors. No wall-clock thresholds: times here are only ticks."""
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pso_ik_ros.core import IkSolver, kernels, load_robot, warmup
from pso_ik_ros.core.collision_sources import collision_from_params
from pso_ik_ros.core.loading import flat_parameters
from pso_ik_ros.core.modes import MODES
from pso_ik_ros.core.planner import plan_path
from pso_ik_ros.core.pso import PsoParams
from pso_ik_ros.core.timing import time_parameterize
from pso_ik_ros.core.warmup import STAGES, Background, run_stage, start_background, warm_up


def _signatures() -> tuple[int, int]:
    """(signatures in memory, cache misses) over every kernel."""
    dispatchers = warmup._dispatchers()
    return (sum(len(d.signatures) for d in dispatchers),
            sum(sum(d.stats.cache_misses.values()) for d in dispatchers))


@pytest.fixture(scope="module")
def sda():
    robot = load_robot("sda20d")
    return robot, collision_from_params(robot, flat_parameters("sda20d"))


def test_every_stage_names_kernels_that_exist():
    assert set(warmup.STAGE_KERNELS) == set(STAGES) == set(warmup.STAGE_SECONDS)
    for names in warmup.STAGE_KERNELS.values():
        for name in names:
            assert getattr(kernels, name).py_func


def test_after_every_stage_serving_compiles_nothing_more(sda):
    robot, model = sda
    warm_up(robot)
    before = _signatures()
    target = robot.fk(robot.mid + 0.2)
    solver = IkSolver(robot, PsoParams.preset("default"), rng=3, timeout=0.5, collision=model)
    solver.solve(target)
    solver.solve(target, seed=robot.mid)
    plan = plan_path(solver, np.stack([target, target]), seed=robot.mid)
    time_parameterize(np.stack([robot.mid, plan.q[-1]]), robot.max_velocity,
                      robot.max_acceleration)
    for mode in MODES:
        solver.solve(target, seed=robot.mid, mode=mode, timeout=0.05)
    solver.solve_many(target, 3, timeout=0.05)
    IkSolver(robot, PsoParams.preset("paper", max_generations=2), rng=0).solve(target)
    assert _signatures() == before


def test_stage_solve_alone_is_all_a_default_solve_needs():
    """In a fresh process (the shared cache, warm after the session's warm-up): stage "solve",
    then default solves with the robot's collision model, seeded and not, compile nothing."""
    code = (
        "import numpy as np\n"
        "from pso_ik_ros.core import IkSolver, load_robot, warmup\n"
        "from pso_ik_ros.core.collision_sources import collision_from_params\n"
        "from pso_ik_ros.core.loading import flat_parameters\n"
        "robot = load_robot('sda20d')\n"
        "model = collision_from_params(robot, flat_parameters('sda20d'))\n"
        "warmup.warm_up(robot, stages=['solve'])\n"
        "count = lambda: sum(len(d.signatures) for d in warmup._dispatchers())\n"
        "before = count()\n"
        "solver = IkSolver(robot, rng=1, timeout=0.5, collision=model)\n"
        "for q in (robot.mid + 0.2, robot.mid - 0.3):\n"
        "    solver.solve(robot.fk(q)); solver.solve(robot.fk(q), seed=robot.mid)\n"
        "print(count() - before)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=dict(os.environ))
    assert out.stdout.strip().splitlines()[-1] == "0"


def test_a_cold_stage_is_announced_then_ticks_then_ends(monkeypatch):
    lines = []

    def slow(robot):
        time.sleep(0.35)
        kernels.target_distance(np.eye(4))

    monkeypatch.setitem(warmup._RUNNERS, "swarm", slow)
    monkeypatch.setattr(warmup, "cache_is_cold", lambda stage: True)
    run_stage(None, "swarm", lines.append, tick=0.05)
    assert lines[0].startswith("compiling kernels for this machine (stage 'swarm'): first start")
    assert f"about {warmup.STAGE_SECONDS['swarm']} s" in lines[0]
    ticks = [line for line in lines if line.startswith("still compiling stage 'swarm': ")]
    assert ticks and all("signatures so far" in line for line in ticks)
    lines.clear()
    monkeypatch.setattr(warmup, "cache_is_cold", lambda stage: None)
    run_stage(None, "swarm", lines.append, tick=10.0)
    assert lines == ["loading or compiling kernels (stage 'swarm')"]


def test_a_warm_start_says_one_line():
    robot = load_robot("sia20d")
    warm_up(robot)
    assert warmup.cache_is_cold("solve") is False       # in memory now
    lines = []
    result = warm_up(robot, progress=lines.append)
    assert lines == [result.summary()] and "loaded 0 compiled kernels (all stages)" in lines[0]
    assert warm_up(robot, stages=["solve"]).stages == ("solve",)


def test_an_unknown_stage_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown warm-up stage.*'approach'"):
        warm_up(load_robot("sia20d"), stages=["solve", "approach"])
    with pytest.raises(ValueError, match="unknown"):
        start_background(None, ["nope"])


def test_background_reports_readiness_in_order_and_keeps_an_error():
    gate = threading.Event()
    lines = []

    def runner(stage):
        if stage == "modes":
            gate.wait(5.0)
        if stage == "swarm":
            raise RuntimeError("boom")
        return 0, 0, 0.0

    handle = Background(None, ["paths", "modes", "swarm", "paper"], lines.append, runner)
    assert handle.wait("paths", 5.0) and handle.ready("paths")
    assert not handle.ready("modes") and not handle.wait("modes", 0.01)
    assert handle.ready("solve")                        # not this handle's: warmed before
    gate.set()
    assert handle.wait("modes", 5.0)
    assert not handle.wait("swarm", 5.0) and not handle.ready("swarm")
    assert handle.wait("paper", 5.0) and handle.join(5.0)
    assert isinstance(handle.error, RuntimeError) and list(handle.errors) == ["swarm"]
    assert any("stage 'swarm' failed: RuntimeError: boom" in line for line in lines)


def test_background_warms_real_stages():
    robot = load_robot("sia20d")
    lines = []
    handle = start_background(robot, ["modes", "paper"], lines.append)
    assert handle.wait("paper", 300.0) and handle.ready("modes") and handle.error is None
    assert handle.join(10.0) and handle.result is not None
    assert lines[-1].startswith("background ")


def test_the_module_prints_its_progress_and_a_summary_per_robot():
    out = subprocess.run([sys.executable, "-m", "pso_ik_ros.core.warmup", "sia20d",
                          "--stages", "solve"], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1].startswith("[warmup] sia20d: ")
