"""pso-ik-stress load: concurrent client processes (multiprocessing, spawn), then the same while
the node solves a long Path."""
from __future__ import annotations

import multiprocessing
import os
import queue
import time
from dataclasses import dataclass

import numpy as np

from .link import NodeLink, RequestChecker, final_check, pump_requests, solve_home
from .paths import PathCase, check_path, long_path, path_refusal
from .report import P50_P99, TALLY_HEADER, Report, Tally, percentiles_ms, tally_rows
from .requests import IkRequest, RequestFuzzer, Workspace, quaternion_xyzw
from .settings import LOAD_SETTINGS, NodeSettings, stress_robot


@dataclass
class LoadJob:
    """What one client process does (picklable for multiprocessing's spawn)."""

    index: int
    namespace: str
    requests: int
    seed: int
    window: int
    timeout: float
    settings: NodeSettings
    domain_id: str | None


def load_requests(robot, settings, rng, n: int, client: int) -> list[IkRequest]:
    """Mixed targets: 60 % reachable (FK of random joints), 20 % beyond reach, 20 % within
    reach of the base but impossible; every request carries (client, index) in its ident."""
    space = Workspace(robot)
    fuzzer = RequestFuzzer(robot, settings, rng)
    out = []
    for i in range(n):
        u = rng.random()
        if u < 0.6:
            target, _ = space.reachable(rng)
            category = "reachable"
        elif u < 0.8:
            target, category = space.beyond_reach(rng, 1.05, 3.0), "beyond_reach"
        else:
            target, category = space.impossible(rng), "impossible"
        request = fuzzer.make(category, target[:3, 3], quaternion_xyzw(target), [])
        request.ident = client * 1_000_000 + i
        out.append(request)
    return out


def _load_client(job: LoadJob, ready, go, results) -> None:
    """One client process: its own rclpy context and node; reports a dict on ``results``."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if job.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = job.domain_id
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    out = {"index": job.index, "error": None}
    try:
        node = rclpy.create_node(f"pso_ik_stress_client_{job.index}", context=context)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        link = NodeLink(node, job.namespace)
        link.spin = lambda timeout=0.005: executor.spin_once(timeout_sec=timeout)
        deadline = time.monotonic() + 30
        while not link.client.service_is_ready() and time.monotonic() < deadline:
            link.spin(0.05)
        link.warm_up(max(1.0, deadline - time.monotonic()))
        ready.put(job.index)
        if not go.wait(120):
            raise RuntimeError("no start signal")
        robot = stress_robot()
        requests = load_requests(robot, job.settings, np.random.default_rng(job.seed),
                                 job.requests, job.index)
        checker = RequestChecker(robot, job.settings, None)
        start = time.monotonic()
        pump_requests(link, checker.sent(requests), checker.on_answer, checker.on_lost,
                      on_retry=checker.on_retry,
                      window=job.window, timeout=job.timeout)
        out.update(tallies=checker.tallies, records=checker.records, wrong=checker.wrong,
                   lost=checker.lost, retried=checker.retried, problems=checker.problems,
                   start=start,
                   end=time.monotonic())
        executor.shutdown()
        node.destroy_node()
    except Exception as exc:  # reported by the coordinator
        import traceback
        out["error"] = f"{exc}\n{traceback.format_exc()}"
    finally:
        rclpy.try_shutdown(context=context)
        results.put(out)


def _load_phase(link: NodeLink, process, settings, *, clients, requests, seed, window, timeout,
                path_case=None, report=None, progress=None):
    """Run ``clients`` client processes once; with ``path_case``, publish that Path right
    before they start and follow it. Returns (tallies, records, wrong, lost, path_info)."""
    ctx = multiprocessing.get_context("spawn")
    ready, results, go = ctx.Queue(), ctx.Queue(), ctx.Event()
    jobs = [LoadJob(i, link.namespace, requests, seed * 1000 + i, window, timeout, settings,
                    os.environ.get("ROS_DOMAIN_ID")) for i in range(clients)]
    procs = [ctx.Process(target=_load_client, args=(job, ready, go, results), daemon=True)
             for job in jobs]
    for p in procs:
        p.start()
    deadline = time.monotonic() + 120
    n_ready = 0
    while n_ready < clients and time.monotonic() < deadline:
        try:
            ready.get(timeout=0.1)
            n_ready += 1
        except queue.Empty:
            if not all(p.is_alive() for p in procs):
                break
    path_info = None
    n_status, n_traj = len(link.statuses), len(link.trajectories)
    if path_case is not None:
        # A Path starts from the node's last solution: make it the home pose, where the long
        # Path starts, so that its outcome does not depend on the clients' last request.
        if solve_home(link, stress_robot()) is None:
            report.problem("no answer to the home solve before the long Path")
        link.path_pub.publish(path_case.msg)
        path_info = {"sent": time.monotonic()}
        deadline = time.monotonic() + 0.3   # the node takes the Path (and its seed) first
        while time.monotonic() < deadline:
            link.spin(0.01)
    go.set()
    outs = []
    overall = time.monotonic() + timeout + requests * clients * 2.0
    while len(outs) < clients and time.monotonic() < overall:
        link.spin(0.01)
        try:
            outs.append(results.get_nowait())
        except queue.Empty:
            pass
        if process.process.poll() is not None:
            break
        if path_info is not None and "status" not in path_info and len(link.statuses) > n_status:
            path_info["arrival"], path_info["status"] = link.statuses[n_status]
    if path_info is not None:
        end = time.monotonic() + (600 if process.process.poll() is None else 0)
        while time.monotonic() < end and (len(link.statuses) <= n_status
                                          or (link.statuses[n_status][1].published
                                              and len(link.trajectories) <= n_traj)):
            link.spin(0.02)
        if len(link.statuses) > n_status:
            path_info["arrival"], path_info["status"] = link.statuses[n_status]
        path_info["trajectories"] = [m for _, m in link.trajectories[n_traj:]]
        path_info["extra_statuses"] = len(link.statuses) - n_status - 1
    for p in procs:
        p.join(10)
        if p.is_alive():
            p.kill()
    tallies, records, wrong, lost = {}, [], 0, 0
    for out in outs:
        if out["error"]:
            report.problem(f"client {out['index']} failed: {out['error']}")
            report.counts["client errors"] = report.counts.get("client errors", 0) + 1
            continue
        for name, tally in out["tallies"].items():
            tallies.setdefault(name, Tally()).add(tally)
        records += out["records"]
        wrong += out["wrong"]
        lost += out["lost"]
        if out.get("retried"):
            report.counts["sent again (no answer in 10 s)"] = \
                report.counts.get("sent again (no answer in 10 s)", 0) + out["retried"]
        for text in out["problems"]:
            report.problem(f"client {out['index']}: {text}")
    missing = clients - len(outs)
    if missing:
        report.counts["client errors"] = report.counts.get("client errors", 0) + missing
        report.problem(f"{missing} client process(es) reported nothing")
    return tallies, records, wrong, lost, path_info


def run_load(node, namespace: str, process, settings: NodeSettings = LOAD_SETTINGS, *,
             clients: int = 4, requests: int = 500, path_poses: int = 2000, seed: int = 0,
             window: int = 2, timeout: float = 120.0, progress=None) -> Report:
    """Phase 1: ``clients`` processes x ``requests`` mixed requests. Phase 2: the same while a
    ``path_poses`` Path (published just before the clients start) is solved by the node."""
    from ...conversions import path_message
    robot = stress_robot()
    link = NodeLink(node, namespace)
    link.wait_ready(60.0)
    report = Report(f"LOAD: {clients} client processes x {requests} requests"
                    + (f", then the same with a {path_poses}-pose Path" if path_poses > 0 else ""))
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (default preset)",
                     f"clients: multiprocessing (spawn), each its own rclpy context and node, "
                     f"at most {window} requests outstanding; 60 % reachable (FK of random "
                     "joints), 20 % beyond reach, 20 % within reach of the base but impossible; "
                     f"lost = no answer within {timeout:g} s"]
    figures = []
    wrong_total = lost_total = 0
    phases = [("phase 1 (service only)", None)]
    if path_poses > 0:
        targets = long_path(robot, path_poses)
        msg = path_message(targets, robot.base_frame)
        phases.append((f"phase 2 (during a {path_poses}-pose Path)",
                       PathCase("long_path", msg, targets, path_refusal(robot, settings, msg))))
    for index, (name, path_case) in enumerate(phases):
        if progress:
            progress(f"load: {name}")
        start = time.monotonic()
        tallies, records, wrong, lost, info = _load_phase(
            link, process, settings, clients=clients, requests=requests, seed=seed + index,
            window=window, timeout=timeout, path_case=path_case, report=report)
        elapsed = time.monotonic() - start
        wrong_total += wrong
        lost_total += lost
        sent = sum(t.sent for t in tallies.values())
        answered = sum(t.answered for t in tallies.values())
        p50, p99 = percentiles_ms([r[1] for r in records], P50_P99)
        figures += [(f"{name}: requests sent / answered", f"{sent} / {answered}"),
                    (f"{name}: wrong / lost", f"{wrong} / {lost}"),
                    (f"{name}: latency p50 / p99", f"{p50:.1f} / {p99:.1f} ms"),
                    (f"{name}: wall time", f"{elapsed:.1f} s")]
        report.tables.append((f"{name}: requests by category", TALLY_HEADER, tally_rows(tallies)))
        report.values[f"phase{index + 1}"] = dict(sent=sent, answered=answered, wrong=wrong,
                                                  lost=lost, p50_ms=p50, p99_ms=p99)
        if clients * requests - sent:
            report.counts["unsent"] = report.counts.get("unsent", 0) + clients * requests - sent
        if path_case is not None:
            figures += _path_figures(robot, settings, path_case, info, records, report)
    report.figures += figures
    final_check(link, process, robot, settings, report)
    report.figures[0:0] = [("node crashes", str(report.counts.get("crashes", 0))),
                           ("wrong answers", str(wrong_total)),
                           ("lost responses", str(lost_total))]
    report.counts.update(wrong=wrong_total + report.counts.get("wrong", 0), lost=lost_total)
    link.destroy()
    return report


def _path_figures(robot, settings, case, info, records, report) -> list:
    status = info.get("status")
    if status is None:
        report.counts["lost"] = report.counts.get("lost", 0) + 1
        report.problem("the long Path got no PathStatus")
        return [("long Path: PathStatus", "NONE (lost)")]
    trajectories = info["trajectories"]
    problems = check_path(robot, settings, case, status,
                          trajectories[0] if trajectories else None)
    if len(trajectories) > 1 or info["extra_statuses"] > 0:
        problems.append(f"{len(trajectories)} trajectories, {1 + info['extra_statuses']} "
                        "statuses for one Path")
    if not status.published:
        problems.append("expected published, solved = all poses")
    if problems:
        report.counts["wrong"] = report.counts.get("wrong", 0) + 1
        report.problem(f"long Path: {'; '.join(problems)}; status: {status.message[:200]!r}")
    during = [lat for sent, lat, _ in records if info["sent"] <= sent <= info["arrival"]]
    p50, p99 = percentiles_ms(during, P50_P99)
    report.values["long_path"] = dict(published=status.published, solved=status.solved,
                                      poses=status.poses, problems=problems,
                                      requests_during=len(during), p99_during_ms=p99)
    outcome = (f"published={status.published}, solved {status.solved}/{status.poses}, fraction "
               f"{status.fraction:.3f}, node solve time {status.solve_time:.2f} s"
               + ("; trajectory checked by FK" if not problems else "; WRONG"))
    return [("long Path: PathStatus", outcome),
            ("long Path: publish to PathStatus", f"{info['arrival'] - info['sent']:.2f} s"),
            ("service during the long Path: requests / p50 / p99",
             f"{len(during)} / {p50:.1f} ms / {p99:.1f} ms")]
