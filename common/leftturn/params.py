"""The one Sec. 7.4 parameter set of the left turn, shared by the batch run
(sim/leftturn/sim.Scenario) and the real-time run (services' scenario_params).

Sec. 7.4: ve = vp = 0.038 m/s, r_e = 1 m, r_p = 3 m, l = 0.33 m (the robots' diameter), and
"in both the robotic and computer simulations, the pursuer started at location
y(t0) = [5.35 m, 1.576 m, -pi/2]". Sec. 7.4.2 restates the start as [5.35 m, 1.58 m, -pi/2]
beside the evader's x(t0) = [0.46 m, 0.53 m, pi/2] -- the same point rounded to the two
decimals of that sentence -- so 1.576 is the value (the real-time run used 1.58 until the two
were made one). The road's geometry is common/leftturn/road; the path generator's zeta1,
zeta2, gamma are PlannerConfig's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where used: common/graph reads these numbers, and `swerve --help`
    from ..dynamics.car import Car  # must not wait for numpy and numba to load
    from ..pursuit.game import Game


@dataclass(frozen=True)
class LeftTurnParams:
    ve: float = 0.038  # evader speed (m/s)
    vp: float = 0.038  # pursuer speed (m/s)
    re: float = 1.0  # evader's turn radius (m)
    rp: float = 3.0  # pursuer's turn radius (m)
    l: float = 0.33  # collision radius: the robots' diameter (m)
    pursuer0: tuple = (5.35, 1.576, -math.pi / 2)  # y(t0), Sec. 7.4
    evader0: tuple = (0.46, 0.53, math.pi / 2)  # x(t0) of the robot runs, Sec. 7.4.2
    turn_x1_range: tuple = (4.5, 5.35)  # the pursuer's random turn point (Sec. 7.4.2)
    dT: float = 0.5  # control and EKF period (s)
    plan_every_s: float = 4.0  # the path generator's replanning period (s)
    meas_period: float = 0.5  # Cricket range period (s)
    t_max: float = 400.0  # a maneuver that has not ended by then is a timeout (s)

    @property
    def game(self) -> Game:
        """The reduced model the evader plans with (Prop. 5): vp, ve, r = r_p, l."""
        from ..pursuit.game import Game

        return Game(self.vp, self.ve, self.rp, self.l)

    @property
    def evader_car(self) -> Car:
        from ..dynamics.car import Car

        return Car(self.ve, self.re)

    @property
    def pursuer_car(self) -> Car:
        """Eq. 7.2: the pursuer's motion has the car's form with d = u."""
        from ..dynamics.car import Car

        return Car(self.vp, self.rp)

    def service_params(self) -> dict:
        """The keys the real-time nodes read from their config (`params`)."""
        return {"ve": self.ve, "vp": self.vp, "re": self.re, "rp": self.rp, "l": self.l,
                "dT": self.dT, "plan_every_s": self.plan_every_s,
                "meas_period": self.meas_period, "t_max": self.t_max,
                "start": {"evader": list(self.evader0), "pursuer": list(self.pursuer0)}}


SEC_7_4 = LeftTurnParams()
# Eq. 7.41's second row in the evader's planner (common/leftturn/planner's module doc): as
# printed, or the earlier difference form; the first is the default of the batch and live runs
ROW2_FORMS = ("printed", "difference")
