"""Named frames: the anchor a frame hangs from and the chain of transforms from that anchor to the frame.

This is the one walk that turns a frame name into a pose, used by plain `validate` (unknown parents and cycles,
at their line), the simulated scene (object and camera poses), the collision world, the run
(`RunContext.frame_pose`) and `validate --deep`. Each of them multiplies the chain with its own matrices.

An anchor is `world`, a robot link (`tcp` included) or an object the caller evaluates itself at the time of use
(a free object, where the simulation has it now). An object that is not an anchor is walked through: its `pose`
is one more transform of the chain, given in its own `pose.frame`.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from manipctl.spec.poses import Pose, Transform
from manipctl.spec.scene import FrameSpec, SceneObject
from manipctl.spec.suggest import closest

AnchorKind = Literal["world", "link", "object"]


class FrameError(ValueError):
    """A frame that does not resolve: an unknown name or a cycle of parents."""

    def __init__(self, message: str, kind: Literal["unknown", "cycle"], names: tuple[str, ...]) -> None:
        super().__init__(message)
        self.kind: Literal["unknown", "cycle"] = kind
        self.names = names
        """The unknown name, or the frames of the cycle."""


@dataclass(frozen=True)
class FrameChain:
    """`T_anchor_frame` as the product of `links`, from the anchor outward."""

    anchor: str
    kind: AnchorKind
    links: tuple[Transform | Pose, ...]

    def matrix(self, matrix_of: Callable[[Transform | Pose], np.ndarray]) -> np.ndarray:
        """`T_anchor_frame` (4x4), with `matrix_of` giving the 4x4 matrix of one link of the chain."""
        T = np.eye(4)
        for link in self.links:
            T = T @ matrix_of(link)
        return T

    def fixed(self, base_link: str) -> bool:
        """Whether the frame stands still in the world: anchored in the world or on the robot's base link."""
        return self.kind == "world" or (self.kind == "link" and self.anchor == base_link)


def frame_chain(
    name: str,
    frames: Mapping[str, FrameSpec],
    objects: Mapping[str, SceneObject],
    links: Collection[str],
    *,
    anchors: Collection[str] = (),
    inside: Sequence[str] = (),
) -> FrameChain:
    """The chain of frame `name`: task/world frames, objects (walked through unless in `anchors`) and robot links.

    `inside`: names being resolved already (an object resolving its own pose frame passes
    its name, so that an object placed in its own frame is a cycle). Raises FrameError.
    """
    path = list(inside)
    kind: AnchorKind
    links_out: list[Transform | Pose] = []
    current = name
    while True:
        if current in path:
            cycle = [*path[path.index(current) :], current]
            raise FrameError(f"frames form a cycle: {' -> '.join(cycle)}", "cycle", tuple(cycle))
        if current == "world":
            anchor, kind = "world", "world"
            break
        if current in frames:
            path.append(current)
            links_out.append(frames[current].transform)
            current = frames[current].parent
            continue
        if current in objects:
            if current in anchors:
                anchor, kind = current, "object"
                break
            path.append(current)
            links_out.append(objects[current].pose)
            current = objects[current].pose.frame
            continue
        if current in links:
            anchor, kind = current, "link"
            break
        known = sorted({"world", *frames, *objects})
        hint = closest(current, [*known, *links])
        did = f" (did you mean '{hint}'?)" if hint else ""
        message = f"unknown frame '{current}'{did}; frames: {', '.join(known)} or a robot link"
        raise FrameError(message, "unknown", (current,))
    links_out.reverse()
    return FrameChain(anchor, kind, tuple(links_out))


__all__ = ["AnchorKind", "FrameChain", "FrameError", "frame_chain"]
