"""The node's first start after an install, over real DDS: with a cold numba cache (a fresh
NUMBA_CACHE_DIR, so the shared cache is not touched) it says it is compiling, shows progress,
serves ~/solve_ik once the default solve's kernels are ready, before the rest have compiled in
the background, and a Path that comes meanwhile waits for them and says so.

Slow by nature (the kernels compile: about 30 s, then 15 s more in the background); no
wall-clock threshold: only the order of events is checked."""
import numpy as np

from pso_ik_interfaces.srv import SolveIK
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import line_path, pose_errors
from pso_ik_ros.launching import NodeProcess, ros_environment, wait_for

from checks import SIA
from conftest import IkClient

COMPILE_TIMEOUT = 600.0              # [s] a generous bound on a loaded machine


def test_a_cold_cache_serves_the_default_solve_before_the_rest_has_compiled(ros_node,
                                                                            tmp_path):
    env = ros_environment()
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    process = NodeProcess(["-r", "__node:=pso_ik_cold", "-p", "rng_seed:=2"], env=env,
                          log_path=str(tmp_path / "node.log"))
    try:
        client = IkClient(ros_node, "/pso_ik_cold")
        alive = lambda: process.process.poll() is None  # noqa: E731
        assert wait_for(lambda: client.client.service_is_ready() or not alive(),
                        COMPILE_TIMEOUT, client.spin), process.log()
        assert alive(), process.log()
        target = SIA.fk(SIA.home)
        answer = None
        for _ in range(20):                  # the first responses may be dropped (launching)
            future = client.client.call_async(SolveIK.Request(target=matrix_to_pose(target)))
            if wait_for(future.done, 5.0, client.spin):
                answer = future.result()
                break
            client.client.remove_pending_request(future)
        log = process.log()
        assert answer is not None and answer.success, log
        position, angle = pose_errors(target, SIA.fk(np.array(answer.solution.position)))
        assert position <= 1e-6 and angle <= 1e-5
        # it said it was compiling, showed progress, and served before the background ended
        assert "compiling kernels for this machine (stage 'solve')" in log, log
        assert "still compiling stage 'solve'" in log, log
        assert "background compiled" not in log, log
        # a Path now waits for the 'paths' kernels, and says so
        assert wait_for(lambda: client.publisher.get_subscription_count() > 0, 30.0,
                        client.spin)
        n_status = len(client.statuses)
        targets = line_path(target, (0.0, 1.0, 0.0), length=0.02, points=5)
        client.publisher.publish(path_message(targets, "base_link"))
        assert wait_for(lambda: len(client.statuses) > n_status, COMPILE_TIMEOUT, client.spin)
        status = client.statuses[n_status]
        assert status.published, status.message
        assert "for the 'paths' kernels" in status.message, status.message
    finally:
        process.stop()
