"""What a run reports: per-step results, success checks and final object poses (text table or JSON)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

StepStatus = Literal["succeeded", "failed", "skipped"]
RunStatus = Literal["succeeded", "failed"]


@dataclass(frozen=True)
class StepReport:
    """How one step went."""

    name: str
    type: str
    status: StepStatus
    planning_s: float
    """Wall time spent planning [s]."""
    exec_s: float
    """Simulated execution time [s]."""
    message: str

    def to_json(self) -> dict[str, object]:
        return {
            "name": self.name,
            "type": self.type,
            "status": self.status,
            "planning_s": round(self.planning_s, 6),
            "exec_s": round(self.exec_s, 6),
            "message": self.message,
        }


@dataclass(frozen=True)
class CheckReport:
    """One success condition evaluated on the simulated world."""

    description: str
    passed: bool
    detail: str = ""

    def to_json(self) -> dict[str, object]:
        return {"description": self.description, "passed": self.passed}


@dataclass(frozen=True)
class ObjectPose:
    xyz: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]

    def to_json(self) -> dict[str, list[float]]:
        return {"xyz": [round(v, 6) for v in self.xyz], "quat_xyzw": [round(v, 6) for v in self.quat_xyzw]}


@dataclass(frozen=True)
class RunReport:
    """The result of `manipctl run`."""

    task: str
    seed: int
    log: str | None
    steps: tuple[StepReport, ...]
    checks: tuple[CheckReport, ...]
    objects: dict[str, ObjectPose] = field(default_factory=dict)
    aborted_at: str | None = None
    abort_message: str = ""
    robot_world_contacts: tuple[tuple[str, str, str, float], ...] = ()
    """(step, robot link, other body, max normal force [N]) of contacts no step planned."""

    @property
    def status(self) -> RunStatus:
        ok = self.aborted_at is None and all(s.status == "succeeded" for s in self.steps)
        return "succeeded" if ok and all(c.passed for c in self.checks) else "failed"

    def to_json(self) -> dict[str, object]:
        return {
            "task": self.task,
            "status": self.status,
            "seed": self.seed,
            "log": self.log,
            "steps": [s.to_json() for s in self.steps],
            "checks": [c.to_json() for c in self.checks],
            "objects": {name: pose.to_json() for name, pose in self.objects.items()},
            "contacts": [
                {"step": s, "link": link, "other": other, "max_force": round(f, 3)}
                for s, link, other, f in self.robot_world_contacts
            ],
        }

    def summary_lines(self) -> list[str]:
        """A plain-text summary table."""
        rows = [("step", "type", "status", "plan [s]", "exec [s]", "message")]
        rows += [(s.name, s.type, s.status, f"{s.planning_s:.3f}", f"{s.exec_s:.2f}", s.message) for s in self.steps]
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        lines = ["  ".join(r[i].ljust(widths[i]) for i in range(5)) + "  " + r[5] for r in rows]
        for step, link, other, force in self.robot_world_contacts:
            lines.append(f"unplanned contact in step '{step}': {link} touched {other} ({force:.1f} N)")
        for c in self.checks:
            lines.append(
                f"check {'PASS' if c.passed else 'FAIL'}: {c.description}" + (f" ({c.detail})" if c.detail else "")
            )
        if self.aborted_at is not None:
            lines.append(f"aborted at step '{self.aborted_at}': {self.abort_message}")
        lines.append(f"task {self.task}: {self.status}" + (f", log {self.log}" if self.log else ""))
        return lines
