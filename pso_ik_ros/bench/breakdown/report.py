"""The Markdown page of a breakdown run: per Path length, each stage's median through the node
and in this process, and the done-when ratios."""
from __future__ import annotations

import math

from ..common import finite_median
from .measure import NodeCall, Result

# rclpy's conversions on both ends and the work in process: the round trip with no transport,
# no dispatch, nothing of ours beyond the in-process stages
FLOOR = ("client_request", "request", "poses", "planning", "timing", "trajectory", "response",
         "client_response")
ROUND_TRIP_RATIO = 1.2        # round trip / (in-process planning + timing), at most
PLANNING_RATIO = 1.2          # planning in the node / in process, at most
TIMING_PER_POINT = 0.05e-3    # [s] a point, at most


def _ms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "–"
    ms = 1e3 * seconds
    return f"{ms:.0f}" if ms >= 1000 else f"{ms:.3g}"


def _share(part: float, whole: float) -> str:
    return "–" if not (math.isfinite(part) and whole > 0) else f"{100 * part / whole:.1f} %"


def node_stage(call: NodeCall, name: str) -> float:
    """A node call's stage [s]: the request's way in (sent to the callback's first line), the
    stages the node logged, the rest of its callback, the response's way out (its last line to
    the receipt here)."""
    if name == "request":
        return call.entered - call.sent
    if name == "response":
        return call.received - call.answered
    if name == "rest":
        logged = [call.stages.get(s, math.nan) for s in ("poses", "planning", "timing",
                                                         "trajectory")]
        return call.stages.get("callback", math.nan) - sum(logged)
    if name == "markers":
        return call.markers
    return call.stages.get(name, math.nan)


ROWS = (("request", "request: transport, deserialization, dispatch", "request: deserialization"),
        ("poses", "poses → arrays", "poses → arrays"),
        ("planning", "planning (`core.plan_path`)", "planning (`core.plan_path`)"),
        ("timing", "timing", "timing"),
        ("trajectory", "trajectory message", "trajectory message"),
        ("rest", "the rest of the callback (seed, status, logs)", ""),
        ("response", "response: serialization, transport", "response: serialization"))


def size_table(size) -> tuple[list[str], dict]:
    """The table of one Path length and its figures."""
    node_rt = finite_median([c.round_trip for c in size.node])
    figures = {"round_trip": node_rt}
    lines = [f"### {size.poses} poses", "",
             f"{len(size.node)} calls through the node, each beside the same stages here; "
             f"solved {', '.join(str(c.solved) for c in size.node)} through the node (seeds: "
             f"{', '.join(sorted({c.seed_source for c in size.node}))}), "
             f"{', '.join(str(c.solved) for c in size.local)} here. Medians [ms].", "",
             "| stage | through the node | share of the round trip | in this process |",
             "|---|---|---|---|"]
    for key, node_name, local_name in ROWS:
        node_value = finite_median([node_stage(c, key) for c in size.node])
        local_value = finite_median([c.stages.get(key, math.nan) for c in size.local]) \
            if local_name else math.nan
        figures[f"node_{key}"], figures[f"local_{key}"] = node_value, local_value
        lines.append(f"| {node_name} | {_ms(node_value)} | {_share(node_value, node_rt)} | "
                     f"{_ms(local_value)} |")
    lines.append(f"| **round trip** | **{_ms(node_rt)}** | 100 % | |")
    markers_node = finite_median([c.markers for c in size.node])
    markers_local = finite_median([c.stages.get("markers", math.nan) for c in size.local])
    figures["node_markers"], figures["local_markers"] = markers_node, markers_local
    lines.append(f"| markers, after the answer (not in the round trip) | {_ms(markers_node)} "
                 f"| | {_ms(markers_local)} |")
    for key, name in (("client_request", "the client's request serialization"),
                      ("client_response", "the client's response deserialization")):
        figures[f"local_{key}"] = value = finite_median([c.stages.get(key, math.nan)
                                                   for c in size.local])
        lines.append(f"| {name} (in the round trip's request and response rows) | | | "
                     f"{_ms(value)} |")
    pairs = list(zip(size.node, size.local))
    figures["floor_ratios"] = [
        sum(here.stages[k] for k in FLOOR) / (here.stages["planning"] + here.stages["timing"])
        for here in size.local if "client_response" in here.stages]
    figures["rt_ratios"] = [node.round_trip / (here.stages["planning"] + here.stages["timing"])
                            for node, here in pairs if "timing" in here.stages]
    figures["plan_ratios"] = [node_stage(node, "planning") / here.stages["planning"]
                              for node, here in pairs if "planning" in here.stages]
    return lines, figures


def _ratios(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def done_when(poses: int, f: dict) -> list[str]:
    """The done-when lines of one Path length: each ratio the median of the per-call ratios
    (a call through the node over the same stages here right after it, the same plan), so
    that a drift of the machine falls on both sides of each."""
    rt_ratio, plan_ratio = finite_median(f["rt_ratios"]), finite_median(f["plan_ratios"])
    per_point = max(f["node_timing"], f["local_timing"]) / poses

    def verdict(ok):
        return "holds" if ok else "**does not hold**"
    return [f"- {poses} poses: round trip / (planning + timing in process) "
            f"**{rt_ratio:.2f}** (calls: {_ratios(f['rt_ratios'])}; ≤ {ROUND_TRIP_RATIO}: "
            f"{verdict(rt_ratio <= ROUND_TRIP_RATIO)}; the floor of rclpy's conversions on "
            f"both ends, in process, {finite_median(f['floor_ratios']):.2f}); planning in the "
            f"node / in process "
            f"**{plan_ratio:.2f}** ({_ratios(f['plan_ratios'])}; ≤ {PLANNING_RATIO}: "
            f"{verdict(plan_ratio <= PLANNING_RATIO)}); timing **{1e3 * per_point:.4f} ms a "
            f"point** (the slower of node and process; ≤ {1e3 * TIMING_PER_POINT:g}: "
            f"{verdict(per_point <= TIMING_PER_POINT)})"]


def markdown(result: Result, command: str, machine: str, run_time: str) -> str:
    lines = ["# Where a `~/plan_path` call's time goes", "",
             f"`{command}`", "", machine, "",
             "SIA20D, the paper's square (side 0.25 m) from the home pose; the node seeded by "
             "the mock controller's `joint_states` (100 Hz, at home), default parameters "
             f"(`executor` {result.executor}), its collision model; this process runs the same "
             "stages with the node's functions and parameters, with a solver of the seed the "
             "node's solver had for that call (its debug log says it), so both plan the same "
             "Path the same way. The node's stages "
             "come from its debug line (`path stages [ms]: ...`, logged after the answer), the "
             "request's and response's ways from the times it gives and this process's clock "
             "(the same system clock). "
             "Each call through the node alternates with one here.", ""]
    summary = []
    for size in result.sizes:
        if not size.node:
            continue
        table, figures = size_table(size)
        lines += table + [""]
        summary += done_when(size.poses, figures)
    lines += ["## Done when", "", "Each ratio is the median of the per-call ratios: a call "
              "through the node over the same stages in this process right after it, with the "
              "same solver seed. The floor: the in-process stages a round trip cannot skip "
              "(the client's request serialization, the request's deserialization, the poses, "
              "planning, timing, the trajectory message, the response's serialization, the "
              "client's response deserialization) over planning + timing: what the round trip "
              "would be with no transport and no dispatch.", ""] + summary + [""]
    for note in result.notes:
        lines += ["```", note, "```", ""]
    lines.append(run_time)
    return "\n".join(lines) + "\n"


def failed(result: Result) -> bool:
    return result.died or bool(result.notes) or not result.sizes
