"""Controller P+BC shared by variants A-C: propagation with whole-body conformation by the backbone method."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_controllers import backbone
from snake_controllers.base import Controller, ControllerError, FloatArray, Goals, shape_settled
from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation
from snake_core.config import spec
from snake_core.signals import MODE_POSITION


@dataclass(frozen=True)
class PBcParams:
    step: float = spec(0.2e-3, unit="m", gt=0.0, le=0.01, doc="Delta s: head SCP advance per control cycle")
    cycle: float = spec(0.01, unit="s", gt=0.0, le=1.0, doc="the control cycle Delta s and Delta_SCP refer to")
    delta_scp: float = spec(0.1e-3, unit="m", ge=0.0, le=0.01, doc="Delta_SCP: SCP move per cycle")
    max_bend: float = spec(math.radians(60.0), unit="rad", gt=0.0, le=math.pi, doc="rule 2A joint angle limit")
    bend_factor: float = spec(3.0, ge=0.0, le=100.0, doc="rule 2A moves by this many Delta_SCP")
    contact_threshold: float = spec(0.0, unit="N", ge=0.0, le=20.0, doc="wheel in contact when F exceeds this")
    max_catch_up: float = spec(5.0, ge=1.0, le=100.0, doc="most cycles one update may advance after a pause")
    distance: float | None = spec(
        None, unit="m", gt=0.0, doc="head SCP travel that finishes the propagation (default: the backbone's length)"
    )


class BackboneConformation(Controller):
    """Section 2.2.4, Fig. 5(b). The SCPs persist between cycles: after step 4 they are the commanded chain."""

    Params = PBcParams
    sensors = frozenset({MOTORS, CONTACT, IMU})

    def configure(self) -> None:
        self.lengths = np.asarray(self.robot.links.length[: self.n + 1], dtype=float)
        distance = self.params.distance
        self.distance = float(np.sum(self.lengths)) if distance is None else float(distance)

    def on_reset(self, t0: float, theta: FloatArray) -> None:
        self.scps = backbone.initial_scps(theta[: self.n], self.lengths)
        self.goal = theta[: self.n].copy()
        self.travel = 0.0
        self.last_rules = np.zeros(self.scps.shape[0], dtype=int)

    def compute(self, t: float, dt: float, obs: Observation) -> Goals:
        p = self.params
        cycles = min(dt / p.cycle, p.max_catch_up)
        if cycles <= 0.0:
            return Goals(MODE_POSITION, self.goal.copy())
        world_pitch = float(obs.link_pitch[self.n])
        if not math.isfinite(world_pitch):
            raise ControllerError("P+BC needs the gravity direction: no IMU pitch (S1.2) in the observation")
        seg_pitch = backbone.segment_pitches(self.scps)
        # gravity from the IMU-derived pitch of link n (the backbone's last link, nearest the IMU)
        down = backbone.gravity_down(float(seg_pitch[self.n]), world_pitch)
        contact = obs.contact(p.contact_threshold)
        self.scps, moves = backbone.step(
            self.scps,
            contact,
            self.goal,
            down,
            self.lengths,
            delta=cycles * p.delta_scp,
            advance=cycles * p.step,
            max_bend=p.max_bend,
            bend_factor=p.bend_factor,
        )
        self.last_rules = moves.rule
        self.travel += cycles * p.step
        self.goal = backbone.joint_angles(self.scps)
        # after one body length the initial shape has left the body, but rules 2A-C keep bending it while
        # wheels are out of contact; finished once nothing is left to propagate
        self._finished = self.travel >= self.distance and shape_settled(self.goal)
        return Goals(MODE_POSITION, self.goal.copy())

    def status_values(self) -> dict[str, float]:
        rules = self.last_rules
        return {
            "travel": self.travel,
            "rule_a": float(np.sum(rules == backbone.RULE_A)),
            "rule_b": float(np.sum(rules == backbone.RULE_B)),
            "rule_c": float(np.sum(rules == backbone.RULE_C)),
        }
