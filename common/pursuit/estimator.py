"""The pursuer's estimator of Ch. 6 (Sec. 6.3.2): a Kalman filter on the evader measurements
(filterpy, Eq. 6.11-6.19, gamma = 10, lambda = 40), the speed estimate of Eq. 6.21, and its
average over about 1 s (SpeedAverage); and ControlHold, which of the pursuer's controls the
plant held over a period when a control acts some ticks after it was decided. Pure math: the
caller passes the measurements, the held pursuer control and the period; no clock, no I/O
(services/pursuit/pursuer wires it to the bus)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from ..dynamics.chauffeur import still_evader_flow
from ..errors import InvalidParameter
from .game import Game


def make_filter(dT: float, q_gamma: float = 10.0, r_lambda: float = 40.0) -> KalmanFilter:
    """Eq. 6.11-6.19 with filterpy: state (x1, x2, evader velocity), H = [I 0] (6.16),
    Q = gamma diag(0, 0, 1, 1) (6.14), R = lambda I (6.17).

    The printed transition (6.12) is a constant-velocity model of the *relative* position. In the
    pursuer's rotating frame that velocity is f_P(x, u) + f_E, which swings with omega |x| when the
    pursuer turns far from the evader; measured here, the printed model's v_hat (Eq. 6.21) then
    diverged to 30-60 within 20 s. Since Eq. 6.21 already assumes f_P known, `predict_with`
    puts it into the prediction: the velocity states are the evader's own velocity f_E (which the
    frame rotates at -omega), and v_hat = |velocity states| is exactly Eq. 6.21.
    """
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F = np.array([[1, 0, dT, 0], [0, 1, 0, dT], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)  # 6.12
    kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)  # 6.16
    kf.Q = q_gamma * np.diag([0.0, 0.0, 1.0, 1.0])  # 6.14
    kf.R = r_lambda * np.eye(2)  # 6.17
    kf.P *= 10.0
    return kf


def predict_with(kf: KalmanFilter, game: Game, u: float, dT: float) -> None:
    """One prediction step of the relative dynamics with the pursuer's known motion (exact for a
    held u: rotation about the turn centre), the evader velocity rotating with the frame."""
    w = game.vp * u / game.r
    c, s = np.cos(w * dT), np.sin(w * dT)
    rot = np.array([[c, -s], [s, c]])
    F = np.eye(4)
    if abs(w) > 1e-9:
        F[:2, :2] = rot
        off = (np.eye(2) - rot) @ np.array([game.r / u, 0.0])
        # evader displacement over the hold, approximated at the hold's midpoint orientation
        F[:2, 2:] = dT * np.array([[np.cos(w * dT / 2), -np.sin(w * dT / 2)],
                                   [np.sin(w * dT / 2), np.cos(w * dT / 2)]])
        F[2:, 2:] = rot
    else:
        off = np.array([0.0, -game.vp * dT])
        F[:2, 2:] = dT * np.eye(2)
    kf.predict(u=np.array([[1.0]]), B=np.array([[off[0]], [off[1]], [0.0], [0.0]]), F=F)


def speed_estimate(kf: KalmanFilter) -> tuple[float, float]:
    """Eq. 6.21: v_hat = |f_E estimate|, and its variance to first order."""
    v = kf.x.reshape(-1)[2:]
    s = float(np.hypot(*v))
    n = v / s if s > 1e-9 else np.array([1.0, 0.0])
    return s, float(n @ kf.P[2:, 2:] @ n)


class SpeedAverage:
    """ve is a constant parameter of the game (Sec. 6.3.2), but |f_E estimate| of Eq. 6.21
    swings with the measurement noise (zeta = 0.3: p95 1.5-1.7, max 1.9 for ve = 1), and above
    about 1.6 sigma_2 covers most of the grid: the pursuer turns away from far-off evaders and
    can lose the game (measured). So the published v_hat is a running mean of Eq. 6.21 that
    becomes an exponential average with time constant `tau_s` after the first tau_s."""

    def __init__(self, tau_s: float, dT: float) -> None:
        self.alpha = min(1.0, dT / tau_s) if tau_s > 0 else 1.0
        self.n = 0
        self.value = 0.0

    def update(self, v: float) -> float:
        self.n += 1
        self.value += max(1.0 / self.n, self.alpha) * (v - self.value)
        return self.value


@dataclass(frozen=True)
class Estimate:
    """One step of the estimator: the published v_hat (averaged Eq. 6.21), the variance of the
    raw Eq. 6.21 value, and the filtered relative position."""

    ve_hat: float
    ve_var: float
    x_hat: np.ndarray


class ControlHold:
    """The pursuer's controls in the order the plant's zero-order hold applies them, when a
    control decided on the measurement of tick k acts over [t_{k+delay}, t_{k+delay+1}].

    Eq. 6.21 takes f_P(x, u) as known; the prediction of Eq. 6.11 (`predict_with`) must use the u
    the plant *held* over the period, not the one just decided. With delay = 1 (the live plant:
    it reads the latest u, then publishes z_k and integrates to t_{k+1}) the two differ whenever
    u switches, by a rotation of 2 vp dT |x| / r per unit of u -- 4.8 m at |x| = 12 for a +-1
    switch -- and the filter took that as evader velocity: v_hat 2.2-2.5 for ve = 1 (measured on
    the live runs, whose estimates this reproduces exactly; design notes). The batch of Fig. 6.5
    applies a decided u at once (delay = 0: `held` is the last decision).

    A decision acts `delay` ticks late, so the law is evaluated where the state will be then
    (`lead`): the committed controls' exact pursuer-only flow (f_E = 0, the look-ahead's own
    model, Sec. 5.4.1). Without it the bang-bang laws with a one-tick delay chattered +-1 on every
    tick far behind the pursuer, which then drove straight away (2 of 10 live-timed games lost)."""

    def __init__(self, delay: int, u0: float = 0.0) -> None:
        if delay < 0:
            raise InvalidParameter(f"control delay {delay} ticks: must be >= 0")
        self._u: deque[float] = deque([float(u0)] * (delay + 1), maxlen=delay + 1)

    @property
    def held(self) -> float:
        """The u the plant held over the last period [t_{k-1}, t_k]."""
        return self._u[0]

    @property
    def committed(self) -> tuple[float, ...]:
        """The decided controls still to act, over [t_k, t_{k+delay}], oldest first."""
        return tuple(self._u)[1:]

    def decide(self, u: float) -> None:
        """Record the control decided on this tick's measurement (call once per tick)."""
        self._u.append(float(u))

    def lead(self, x: np.ndarray, game: Game, dT: float) -> np.ndarray:
        """x carried over the committed controls (exact pursuer-only flow): where a control
        decided now starts to act."""
        x1, x2 = float(x[0]), float(x[1])
        for u in self.committed:
            x1, x2 = still_evader_flow(x1, x2, u, game.vp, game.r, dT)
        return np.array([x1, x2])


class SpeedEstimator:
    """The filter, Eq. 6.21 and the average in the order the pursuer runs them on each
    measurement: the first measurement initialises the position (zero velocity), every later one
    predicts over dT under the u the plant held over that period (ControlHold.held), then
    updates."""

    def __init__(self, game: Game, dT: float, q_gamma: float = 10.0, r_lambda: float = 40.0,
                 tau_s: float = 1.0) -> None:
        self.game, self.dT = game, dT
        self.kf = make_filter(dT, q_gamma, r_lambda)
        self.average = SpeedAverage(tau_s, dT)
        self.started = False

    def step(self, z1: float, z2: float, u_held: float) -> Estimate:
        if not self.started:
            self.kf.x = np.array([[z1], [z2], [0.0], [0.0]])
            self.started = True
        else:
            predict_with(self.kf, self.game, u_held, self.dT)
            self.kf.update(np.array([z1, z2]))
        raw, var = speed_estimate(self.kf)
        return Estimate(self.average.update(raw), var, self.kf.x.reshape(-1)[:2].copy())
