"""Writing a robot.yaml for a robot that has none: shared by `manipctl robot import` (from a MoveIt config
package) and `manipctl robot init` (from a bare URDF).

Both fill the same fields from what they know (groups, TCP, gripper, named states, limits, planning), then
write the file, load it, give every actuated joint a servo (`manipctl.sim.gains`) and check the result as
`manipctl validate` does; a robot that does not validate is reported with its diagnostics.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from manipctl.errors import UserError
from manipctl.spec.description import JointInfo, clear_description_cache, read_description
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError


@dataclass(frozen=True)
class WrittenRobot:
    """A robot.yaml written by `robot import` or `robot init`."""

    path: Path
    name: str
    arm_group: str
    tcp_link: str
    gripper: bool
    named_states: tuple[str, ...]
    notes: tuple[str, ...] = ()
    warnings: tuple[Diagnostic, ...] = field(default=(), compare=False)

    def to_json(self) -> dict[str, object]:
        return {
            "path": str(self.path),
            "name": self.name,
            "arm_group": self.arm_group,
            "tcp": self.tcp_link,
            "gripper": self.gripper,
            "named_states": list(self.named_states),
            "notes": list(self.notes),
            "warnings": [w.as_dict() for w in self.warnings],
        }

    def summary(self) -> str:
        lines = [
            f"wrote {self.path}",
            f"robot {self.name}: group {self.arm_group}, TCP {self.tcp_link}, "
            f"{'a gripper' if self.gripper else 'no gripper (motion-only tasks)'}",
            f"named states: {', '.join(self.named_states) or '(none)'}",
        ]
        lines += [f"note: {n}" for n in self.notes]
        lines += [w.format_text() for w in self.warnings]
        return "\n".join(lines)


def relative(path: Path, start: Path) -> str:
    """`path` relative to `start` when they share a root (robot.yaml's paths are relative to it)."""
    try:
        return os.path.relpath(path.resolve(), start.resolve())
    except ValueError:
        return str(path.resolve())


def home_values(joints: dict[str, JointInfo], names: list[str]) -> dict[str, float]:
    """`home` for a robot without one: the URDF's zero where the limits allow it, else mid-limits."""
    out: dict[str, float] = {}
    for name in names:
        j = joints[name]
        inside = j.type == "continuous" or j.lower <= 0.0 <= j.upper
        out[name] = 0.0 if inside else round(0.5 * (j.lower + j.upper), 6)
    return out


def write_robot(config: dict[str, Any], output: Path, *, notes: list[str]) -> WrittenRobot:
    """Write `config` as `output` (robot.yaml), add servo gains, and validate it. Raises DiagnosticError when
    the written robot is invalid (the file stays, for inspection) and UserError when it cannot be written."""
    from manipctl.sim.gains import servo_gains
    from manipctl.spec.validate import check_file

    output.parent.mkdir(parents=True, exist_ok=True)
    header = "# yaml-language-server: $schema=" + relative(_schema_path(), output.parent) + "\n"

    def dump(data: dict[str, Any]) -> None:
        try:
            output.write_text(header + yaml.safe_dump(data, sort_keys=False, width=110), encoding="utf-8")
        except OSError as exc:
            raise UserError(f"cannot write {output}: {exc.strerror or exc}") from None

    dump(config)
    description = read_description(output)
    actuated = [n for n, j in description.joints.items() if j.movable and j.mimic is None]
    try:
        gains = servo_gains(description, actuated)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    config = {**config, "simulation": {"timestep": 0.002, "actuators": {n: g.as_yaml() for n, g in gains.items()}}}
    dump(config)
    clear_description_cache()
    warnings: list[Diagnostic] = []
    errors = check_file(output, warnings=warnings)
    if errors:
        raise DiagnosticError(errors)
    description = read_description(output)
    return WrittenRobot(
        path=output,
        name=description.name,
        arm_group=description.config.arm_group,
        tcp_link=description.config.tcp.link,
        gripper=description.config.gripper is not None,
        named_states=tuple(description.named_states),
        notes=tuple(notes),
        warnings=tuple(warnings),
    )


def _schema_path() -> Path:
    from manipctl.spec.resources import project_root

    return project_root() / "schema" / "robot.schema.json"


__all__ = ["WrittenRobot", "home_values", "relative", "write_robot"]
