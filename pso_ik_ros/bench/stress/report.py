"""The figures of a stress run: per-category counts and latencies (:class:`Tally`), and what one
bench reports (:class:`Report`: key figures, tables, problems, pass or fail)."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..common import percentiles_ms

P50_P99 = (50, 99)         # the percentiles a stress table gives


@dataclass
class Tally:
    """Counts and latencies [s] of one category of requests."""

    sent: int = 0
    answered: int = 0
    solved: int = 0
    refused: int = 0
    wrong: int = 0
    lost: int = 0
    latencies: list = field(default_factory=list)

    def add(self, other: "Tally") -> None:
        for name in ("sent", "answered", "solved", "refused", "wrong", "lost"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.latencies += other.latencies

    def row(self, name: str) -> list[str]:
        p50, p99 = percentiles_ms(self.latencies, P50_P99)
        return [name, str(self.sent), str(self.answered), str(self.solved), str(self.refused),
                str(self.wrong), str(self.lost), f"{p50:.2f}", f"{p99:.2f}"]


TALLY_HEADER = ["category", "sent", "answered", "success", "refused", "wrong", "lost",
                "p50 [ms]", "p99 [ms]"]


def tally_rows(tallies: dict[str, Tally], total_name: str = "all") -> list[list[str]]:
    total = Tally()
    for t in tallies.values():
        total.add(t)
    return [tallies[name].row(name) for name in sorted(tallies)] + [total.row(total_name)]


@dataclass
class Report:
    """What one bench measured: key figures, tables, the problems found, pass or fail."""

    title: str
    notes: list[str] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    tables: list[tuple[str, list[str], list[list[str]]]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    counts: dict = field(default_factory=dict)   # crashes, lost, wrong, ... (must be 0)
    values: dict = field(default_factory=dict)   # the key figures as numbers, for tests
    node_log: str = ""

    @property
    def failed(self) -> bool:
        """Any failure count; a request sent again (and then answered) is not a failure."""
        return any(v for k, v in self.counts.items() if not k.startswith("sent again"))

    def problem(self, text: str, limit: int = 30) -> None:
        if len(self.problems) < limit:
            self.problems.append(text)
        elif len(self.problems) == limit:
            self.problems.append("... (more problems left out)")

    def text(self) -> str:
        out = [f"== {self.title}", *(f"   {n}" for n in self.notes), ""]
        width = max((len(k) for k, _ in self.figures), default=0)
        out += [f"{k:<{width}}  {v}" for k, v in self.figures]
        for caption, header, rows in self.tables:
            out += ["", caption]
            widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
            for r in [header, *rows]:
                out.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                                     for i, (c, w) in enumerate(zip(r, widths))))
        out += ["", "RESULT: " + ("FAIL " + ", ".join(f"{k}={v}" for k, v in self.counts.items()
                                                      if v) if self.failed else "PASS")]
        if self.problems:
            out += ["", "problems:", *(f"  - {p}" for p in self.problems)]
        return "\n".join(out)

    def markdown(self) -> str:
        out = [f"### {self.title}", "", *(f"- {n}" for n in self.notes), "",
               "| figure | value |", "|---|---|", *(f"| {k} | {v} |" for k, v in self.figures)]
        for caption, header, rows in self.tables:
            out += ["", f"{caption}", "", "| " + " | ".join(header) + " |",
                    "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]
        out += ["", "Result: **" + ("FAIL" if self.failed else "PASS") + "**"]
        if self.problems:
            out += ["", "Problems:", "", *(f"- `{p}`" for p in self.problems)]
        return "\n".join(out) + "\n"


class NodeDied(RuntimeError):
    """The node process exited while being driven."""
