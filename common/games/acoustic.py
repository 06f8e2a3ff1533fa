"""The acoustic pursuit-evasion game solved by a one-step Nash equilibrium (Ch. 3).

Per vehicle, state y = (y1, y2, y3, y4) = (x, y, speed, bearing), Eq. 3.1-3.4:
    y1' = y3 sin y4,  y2' = y3 cos y4,  y3' = -c y3 + alpha u1,  y4' = y3 u2 / R,
u1 in [0, 1] (throttle), u2 in [-1, 1] (steering). Y(y0, dt) of Eq. 3.6 is approximated by
forward Euler (the dissertation's choice) with `substeps` Euler steps per game step dt.

One game step (Sec. 3.3.4): for every pair of pure policies (u, d) the transition
probabilities p(s, s', u, d) = p_P(s_P, s_P', u) p_E(s_E, s_E', d) (Eq. 3.13-3.15) are built by
O_i of Eq. 3.11: the Euler end point Y(y, dt) of each agent is spread over the corners of its
cell of the lattice of Sec. 3.2.2 (Eq. 3.7-3.9) with multilinear weights -- the probability
of landing on a node falls linearly with the distance to it, and the expected next state is the
Euler end point. The cost Eq. 3.27,
    J(u, d) = W' [ P(s' in S_OVER,P),  P(s' not in S_OVER,E),  E P_TP(s'),  E (1 - P_FP(s')) ],
is the value matrix; the pursuer maximises, the evader minimises; p*, q* come from the LP of
Sec. 2.2 (common/games/matrix); the controls are drawn from p*, q* (Sec. 2.2: "a random number
generator over the pure distributions") and the true state evolves by Y.

Sensing (Sec. 3.2.4 with Eq. 3.28/3.29, eps = eta = 1):
    S_E = eps y3_E + eta d1                     (3.16, 3.28, 3.29; E_P = 0 for the pursuer)
    P_OUT = S_E / max S_E,  max S_E = eps alpha_E / c_E + eta    (3.20; top speed, full throttle)
    d_EFF = sqrt(d^2 / P_OUT * P_REF),  P_REF = 1               (3.19)
    P_TP = min(1, C_D d_EFF^-gamma),  gamma = 2                 (3.18 with d -> d_EFF)
    P_FP = min(1, C_FP + N(y3_P)),  N(v) = beta v / (alpha_P / c_P)   (3.21)
    R_SENSE = (C_R / P_FP)^(1/gamma)                            (3.22)
Game over (Eq. 3.23): capture when d_EFF < target, escape when d_EFF > R_SENSE; both sets are
absorbing (Eq. 3.24): the game stops there. The sound of a state is the one emitted over the
step that led to it (the throttle held during that step).

Observations (Eq. 3.30/3.31): the pursuer observes the true state while d_EFF < R_SENSE (and
the game is over otherwise); the evader observes the true state. So the value matrix is built on
the true state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter
from .matrix import saddle

OUTCOMES = ("capture", "cycle", "escape")
# the open readings of the text and their values (AcousticParams; the first is the default)
CHOICES = {
    "sound_of": ("index", "speed"),
    "fp_speed": ("v_top", "speed", "node", "none"),
    "tp_at": ("next", "now"),
    "tn_at": ("next", "now"),
    "rs_at": ("next", "now"),
    "throttle_sound": (True, False),
    "transition": ("multilinear", "nearest", "point"),
    "state": ("continuous", "lattice"),
    "tie": ("coast", "throttle", "lp"),
    "lp_roles": ("text", "swapped"),
}


@dataclass(frozen=True)
class Vehicle:
    """Performance coefficients C = (c, alpha, R) of Eq. 3.3/3.4."""

    alpha: float          # maximum acceleration
    c: float = 1.0        # dissipation
    R: float = math.inf   # minimal turning radius (inf: no turning, the straight line of Sec. 3.4)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.alpha) and self.alpha >= 0):
            raise InvalidParameter(f"alpha must be a finite number >= 0, got {self.alpha!r}")
        if not (math.isfinite(self.c) and self.c > 0):
            raise InvalidParameter(f"dissipation c must be positive, got {self.c!r}")
        if not self.R > 0:
            raise InvalidParameter(f"turning radius R must be positive, got {self.R!r}")

    @property
    def top_speed(self) -> float:
        return self.alpha / self.c


@dataclass(frozen=True)
class AcousticParams:
    """Sec. 3.4's game: the printed values, and the choices the text leaves open (README)."""

    alpha_e: float = 0.36
    alpha_p: float = 1.5
    c: float = 1.0                  # dissipation of both vehicles
    C_D: float = 50.0
    C_R: float = 810.0
    C_FP: float = 0.1
    beta: float = 0.9
    gamma: float = 2.0
    eps: float = 1.0
    eta: float = 1.0
    P_REF: float = 1.0
    W: tuple = (10.0, 10.0, 1.0, 1.0)
    d0: float = 20.0
    v0: float = 0.35
    controls: tuple = (0.0, 1.0)
    # choices (not printed)
    target: float = 1.0             # capture: d_EFF < target
    dt: float = 0.5                 # game step (s)
    substeps: int = 10              # forward-Euler steps per game step
    lattice: tuple = (0.5, 0.5, math.pi / 16)   # node spacing of y1, y2, y4 (positions, bearing)
    speed_nodes: int = 11           # n_x3: speed nodes on [0, max(top speed, v0)] per vehicle
    sound_of: str = "index"         # W(x3) of Eq. 3.28 on the speed node index x3 (Eq. 3.7, from
                                    # 1) as printed, or "speed": on the speed y3 itself
    # how the one-step cost reads the text (README "Choices"; tests/bench/bench_nash_choices.py
    # scans all of them): the defaults are the reading of session 3
    fp_speed: str = "v_top"         # N(x3) of Eq. 3.21: beta v / v_top ("v_top"), beta v
                                    # ("speed"), beta (x3 - 1) on the node index ("node"), or
                                    # none ("none": P_FP = C_FP, the pursuer's speed ignored)
    tp_at: str = "next"             # term 3 of Eq. 3.27, P_TP(u_v, x_v3, d_vr): on the next
                                    # state ("next") or on the current one with the evader's
                                    # control ("now", as Eq. 3.27 writes its arguments)
    tn_at: str = "next"             # term 4, 1 - P_FP(x_r3): next or current pursuer speed
    rs_at: str = "next"             # R_SENSE of the escape set in term 2: next or current
    throttle_sound: bool = True     # E(d1) of Eq. 3.16 in the sound of the next state
    transition: str = "multilinear" # O_i of Eq. 3.11: "multilinear" over the cell's corners,
                                    # "nearest" node, or "point" (the Euler end point itself)
    state: str = "continuous"       # the true state: "continuous", or "lattice" (snapped to
                                    # the nearest node after each step, a chain on S)
    tie: str = "coast"              # a pure saddle with several security strategies (Theorem
                                    # 2): the first ("coast"), the last ("throttle"), or
                                    # whatever vertex HiGHS returns from the LP ("lp")
    lp_roles: str = "text"          # "text": the pursuer maximises J, the evader minimises it
                                    # (Sec. 3.3.3); "swapped": the pursuer's policies on the
                                    # rows of Theorem 5's LP, the minimiser's (Eq. 2.4, 2.9) --
                                    # the pursuer of Ch. 2.2 minimises; not the text (README)
    t_max: float = 200.0            # a draw at the latest then
    # draw criterion: the state (d, v_P, v_E) comes back within these of a state at least
    # `min_period` s earlier, after `settle` s
    draw_tol: tuple = (0.05, 0.01, 0.01)
    min_period: float = 1.0
    settle: float = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.alpha_e) and self.alpha_e >= 0):
            raise InvalidParameter(f"alpha_e must be a finite number >= 0, got {self.alpha_e!r}")
        for name in ("alpha_p", "c", "C_D", "C_R", "C_FP", "gamma", "d0", "dt", "target",
                     "t_max", "P_REF"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InvalidParameter(f"{name} must be a positive finite number, got {v!r}")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1000):
            raise InvalidParameter(f"substeps must be an integer in [1, 1000], got {self.substeps!r}")
        if len(self.W) != 4 or len(self.lattice) != 3 or min(self.lattice) <= 0:
            raise InvalidParameter("W needs 4 weights and lattice 3 positive spacings")
        if not (isinstance(self.speed_nodes, int) and 2 <= self.speed_nodes <= 10000):
            raise InvalidParameter(f"speed_nodes must be an integer >= 2, got {self.speed_nodes!r}")
        if self.t_max / self.dt > 1e6:
            raise InvalidParameter("at most 1e6 game steps")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise InvalidParameter(f"{name} must be one of "
                                       f"{', '.join(map(str, allowed))}, got {getattr(self, name)!r}")

    @property
    def pursuer(self) -> Vehicle:
        return Vehicle(self.alpha_p, self.c)

    @property
    def evader(self) -> Vehicle:
        return Vehicle(self.alpha_e, self.c)

    def speed_step(self, veh: Vehicle) -> float:
        """Speed lattice spacing of a vehicle: n_x3 nodes on [0, max(top speed, v0)] -- the
        speeds Eq. 3.3 can reach from v0."""
        return max(veh.top_speed, self.v0) / (self.speed_nodes - 1)

    def spacing(self, veh: Vehicle) -> tuple:
        return (self.lattice[0], self.lattice[1], self.speed_step(veh), self.lattice[2])

    def speed_sound(self, v_e):
        """W(x3) = eps x3 (Eq. 3.28): x3 the speed node index (1 at rest) or the speed itself."""
        if self.sound_of == "index":
            return self.eps * (1.0 + np.asarray(v_e) / self.speed_step(self.evader))
        return self.eps * np.asarray(v_e)

    @property
    def sound_max(self) -> float:
        """max S_E (Eq. 3.20): the top speed under full throttle, plus full throttle."""
        return float(self.speed_sound(max(self.evader.top_speed, self.v0))) + \
            self.eta * max(self.controls)


# ---------------------------------------------------------------- dynamics, Eq. 3.1-3.6


def evolve(y, u1: float, u2: float, veh: Vehicle, dt: float, substeps: int) -> np.ndarray:
    """Y(y0, dt, C) of Eq. 3.6 for one vehicle state y = (y1, y2, y3, y4) by forward Euler."""
    y1, y2, y3, y4 = (float(v) for v in y)
    h = dt / substeps
    acc = veh.alpha * float(u1)
    turn = 0.0 if math.isinf(veh.R) else float(u2) / veh.R
    for _ in range(substeps):
        y1, y2, y3, y4 = (y1 + h * y3 * math.sin(y4), y2 + h * y3 * math.cos(y4),
                          y3 + h * (-veh.c * y3 + acc), y4 + h * y3 * turn)
    return np.array([y1, y2, y3, y4])


def spread(y: np.ndarray, spacing) -> tuple[np.ndarray, np.ndarray]:
    """O_i of Eq. 3.11: the lattice nodes around y (4,) and their probabilities (multilinear
    weights; a coordinate on a node contributes one node). Returns (K, 4) nodes, (K,) probs."""
    h = np.asarray(spacing, dtype=float)
    f = y / h
    lo = np.floor(f)
    frac = f - lo
    frac[np.abs(frac) < 1e-9] = 0.0
    nodes = [lo * h]
    probs = [1.0]
    for k in range(4):
        if frac[k] == 0.0:
            continue
        up = [n.copy() for n in nodes]
        for n in up:
            n[k] += h[k]
        probs = [p * (1.0 - frac[k]) for p in probs] + [p * frac[k] for p in probs]
        nodes = nodes + up
    return np.array(nodes), np.array(probs)


def snap(y: np.ndarray, spacing) -> np.ndarray:
    """The lattice node nearest to y (Eq. 3.7-3.9)."""
    h = np.asarray(spacing, dtype=float)
    return np.round(np.asarray(y, dtype=float) / h) * h


# ---------------------------------------------------------------- sensing, Eq. 3.16-3.22


def effective_distance(d, v_e, throttle_e, p: AcousticParams):
    """d_EFF of Eq. 3.19 (inf for a silent evader)."""
    p_out = (p.speed_sound(v_e) + p.eta * np.asarray(throttle_e)) / p.sound_max
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p_out > 0, np.sqrt(np.asarray(d) ** 2 / np.maximum(p_out, 1e-300)
                                           * p.P_REF), np.inf)


def p_true_positive(d_eff, p: AcousticParams):
    """Eq. 3.18 with d replaced by d_EFF."""
    with np.errstate(divide="ignore"):
        return np.minimum(1.0, p.C_D * np.asarray(d_eff, dtype=float) ** (-p.gamma))


def p_false_positive(v_p, p: AcousticParams):
    """Eq. 3.21, P_FP = min(1, C_FP + N(x3)), N by p.fp_speed: beta v / v_top (C_FP at rest to
    C_FP + beta at top speed), beta v, beta (x3 - 1) with x3 the speed node index, or 0."""
    v = np.asarray(v_p, dtype=float)
    if p.fp_speed == "v_top":
        n = p.beta * v / p.pursuer.top_speed
    elif p.fp_speed == "speed":
        n = p.beta * v
    elif p.fp_speed == "node":
        n = p.beta * v / p.speed_step(p.pursuer)
    else:
        n = 0.0 * v
    return np.minimum(1.0, p.C_FP + n)


def sense_radius(v_p, p: AcousticParams):
    """R_SENSE of Eq. 3.22."""
    return (p.C_R / p_false_positive(v_p, p)) ** (1.0 / p.gamma)


def game_over(d, v_p, v_e, throttle_e, p: AcousticParams):
    """(captured, escaped) of Eq. 3.23."""
    de = effective_distance(d, v_e, throttle_e, p)
    return de < p.target, de > sense_radius(v_p, p)


# ---------------------------------------------------------------- one step, Eq. 3.27


def next_states(y: np.ndarray, throttle: float, veh: Vehicle, p: AcousticParams):
    """p_i(s, s', u) of Eq. 3.11 for one vehicle: the lattice nodes s' and their probabilities
    by O_i (p.transition) around the Euler end point Y(y, dt)."""
    end = evolve(y, throttle, 0.0, veh, p.dt, p.substeps)
    if p.transition == "point":
        return end[None, :], np.ones(1)
    h = np.asarray(p.spacing(veh))
    if p.transition == "nearest":
        return (np.round(end / h) * h)[None, :], np.ones(1)
    return spread(end, h)


def cost_terms(yp: np.ndarray, ye: np.ndarray, p: AcousticParams) -> np.ndarray:
    """The four terms of Eq. 3.27, unweighted, for every pair of pure policies: T[i, j, k] for
    the pursuer's u = controls[i], the evader's d = controls[j] (u2 = d2 = 0: the straight
    line), from the true states yp, ye. k = 0: P(s' in S_OVER,P), 1: P(s' not in S_OVER,E)
    (sums of p(s, s', u, d) over the next states s', Eq. 3.14/3.23), 2: P_TP (Eq. 3.18/3.19),
    3: 1 - P_FP (Eq. 3.21); terms 2-3 on the next state or the current one (p.tp_at, p.tn_at)."""
    ctl = np.asarray(p.controls, dtype=float)
    T = np.empty((ctl.size, ctl.size, 4))
    P_next = [next_states(yp, a, p.pursuer, p) for a in ctl]
    E_next = [next_states(ye, a, p.evader, p) for a in ctl]
    d_now = float(np.hypot(ye[0] - yp[0], ye[1] - yp[1]))
    for i in range(ctl.size):
        np_, pp = P_next[i]
        for j in range(ctl.size):
            ne, pe = E_next[j]
            prob = np.outer(pp, pe).ravel()                          # Eq. 3.14/3.15
            dx = ne[None, :, 0] - np_[:, None, 0]
            dy = ne[None, :, 1] - np_[:, None, 1]
            d = np.hypot(dx, dy).ravel()
            vp = np.repeat(np_[:, 2], ne.shape[0])
            ve = np.tile(ne[:, 2], np_.shape[0])
            th = ctl[j] if p.throttle_sound else 0.0
            de = effective_distance(d, ve, th, p)
            cap = de < p.target
            esc = de > sense_radius(vp if p.rs_at == "next" else yp[2], p)
            if p.tp_at == "next":
                tp = prob @ p_true_positive(de, p)
            else:  # P_TP(u_v, x_v3, d_vr): the current distance and speed, this step's throttle
                tp = float(p_true_positive(effective_distance(d_now, ye[2], ctl[j], p), p))
            if p.tn_at == "next":
                tn = prob @ (1.0 - p_false_positive(vp, p))
            else:
                tn = float(1.0 - p_false_positive(yp[2], p))
            T[i, j] = (prob @ cap, prob @ ~esc, tp, tn)
    return T


def value_matrix(yp: np.ndarray, ye: np.ndarray, p: AcousticParams) -> np.ndarray:
    """J[i, j] of Eq. 3.27, W' times the terms of cost_terms, for the pursuer's pure policy
    u = controls[i] and the evader's d = controls[j]."""
    return cost_terms(yp, ye, p) @ np.asarray(p.W, dtype=float)


def throttle_gain(yp: np.ndarray, ye: np.ndarray, p: AcousticParams) -> np.ndarray:
    """What the pursuer's full throttle earns over coasting in each unweighted term of Eq.
    3.27, against each of the evader's controls: G[k, j] = T[throttle, j, k] - T[coast, j, k]
    (cost_terms; controls (0, 1)). W' G[:, j] is the pursuer's gain in J against d = j."""
    T = cost_terms(yp, ye, p)
    return (T[-1] - T[0]).T


def w3_to_throttle(yp: np.ndarray, ye: np.ndarray, p: AcousticParams) -> float:
    """The smallest weight W3 on P_TP (the others as in p.W) with which the pursuer's throttle
    is not strictly dominated by coasting at (yp, ye): min over the evader's controls j with
    G[2, j] > 0 of -(W1 G[0, j] + W2 G[1, j] + W4 G[3, j]) / G[2, j] (throttle_gain; inf if no
    such j, at most 0 if the throttle already pays). A maximising pursuer (Sec. 3.3.3) never
    plays a strictly dominated row, so W3 below this keeps it coasting here."""
    G = throttle_gain(yp, ye, p)
    W = np.asarray(p.W, dtype=float)
    need = [-(W[0] * G[0, j] + W[1] * G[1, j] + W[3] * G[3, j]) / G[2, j]
            for j in range(G.shape[1]) if G[2, j] > 0]
    return float(min(need)) if need else math.inf


def coast_requirement(p: AcousticParams, steps: int = 16, n_ve: int = 6,
                      d_extra: tuple = (0.0, 2.0, 6.0)) -> dict:
    """What a maximising pursuer's first throttle needs of Eq. 3.27's W3 (w3_to_throttle).

    Until the pursuer first throttles, its speed is the coasting one, v_P(n) = Y(v0, n dt) with
    u = 0 (Eq. 3.3), and the evader's is at least that (same c and v0; its throttle only adds),
    so d >= d0 (a straight line, both facing +x2): no capture is possible before that first
    throttle, and it happens in S0 = {v_P = v_P(n), v_E in [v_P(n), max(top speed, v0)],
    d >= d0}. On a grid of S0 (n = 0..steps, n_ve evader speeds, d = d0 + d_extra) this
    returns the smallest W3 with which the throttle is not strictly dominated (`w3_min`, its
    state `at`), and the unweighted term gains of the throttle at the start (`start_gain`,
    throttle_gain, 4 x 2). With W3 = p.W[2] < w3_min the pursuer coasts in S0 (on the grid)."""
    yp0, ye0 = initial_states(p)
    best, at = math.inf, None
    vp = yp0[2]
    for n in range(steps + 1):
        for ve in np.linspace(vp, max(p.evader.top_speed, p.v0), n_ve):
            for dx in d_extra:
                w = w3_to_throttle(np.array([0.0, 0.0, vp, 0.0]),
                                   np.array([0.0, p.d0 + dx, ve, 0.0]), p)
                if w < best:
                    best, at = w, {"t_s": n * p.dt, "v_p": float(vp), "v_e": float(ve),
                                   "d": p.d0 + dx}
        vp = float(evolve([0.0, 0.0, vp, 0.0], 0.0, 0.0, p.pursuer, p.dt, p.substeps)[2])
    return {"w3_min": best, "at": at, "w3_text": float(p.W[2]),
            "start_gain": throttle_gain(yp0, ye0, p).tolist()}


def nash_step(yp: np.ndarray, ye: np.ndarray, p: AcousticParams, backend: str = "highs"):
    """p* (pursuer), q* (evader) and the value of the one-step game J (Eq. 3.27) by Theorem 5
    (common/games/matrix: the rows minimise). p.lp_roles "text": the pursuer maximises J
    (Sec. 3.3.3), so the evader's policies are the LP's rows; "swapped": the pursuer's are,
    and it minimises J. A pure saddle with several security strategies takes the first (coast)
    or the last (throttle) of each player's by p.tie, or the LP's vertex (p.tie == "lp")."""
    J = value_matrix(yp, ye, p)
    swapped = p.lp_roles == "swapped"
    s = saddle(J if swapped else J.T, backend=backend, pure_first=p.tie != "lp")
    pstar, qstar = (s.y, s.z) if swapped else (s.z, s.y)
    if p.tie == "throttle" and not s.by_lp:
        rows, cols = s.security.rows[-1], s.security.cols[-1]
        pstar, qstar = np.zeros_like(pstar), np.zeros_like(qstar)
        pstar[rows if swapped else cols] = 1.0
        qstar[cols if swapped else rows] = 1.0
    return pstar, qstar, s.value, J, s.by_lp


# ---------------------------------------------------------------- the game, Sec. 3.3.4


@dataclass
class AcousticRun:
    alpha_e: float
    outcome: str
    t_end_s: float
    draw_reason: str | None
    period_s: float | None
    lp_solves: int
    series: dict = field(repr=False)   # name -> (N,) arrays, N = steps + 1


def initial_states(p: AcousticParams) -> tuple[np.ndarray, np.ndarray]:
    """Both on the x2 axis facing +x2 (the straight line), the evader d0 ahead; speeds v0."""
    return np.array([0.0, 0.0, p.v0, 0.0]), np.array([0.0, p.d0, p.v0, 0.0])


def play(p: AcousticParams, rng: np.random.Generator, backend: str = "highs") -> AcousticRun:
    """Sec. 3.3.4's loop until capture, escape or a draw (draw criterion: see AcousticParams)."""
    yp, ye = initial_states(p)
    ctl = np.asarray(p.controls, dtype=float)
    steps = int(round(p.t_max / p.dt))
    keys = ("t", "distance", "effective_distance", "speed_p", "speed_e", "u", "d", "P_TP",
            "P_TN", "value")
    ser = {k: [] for k in keys}
    lp = 0
    outcome, reason, period = None, None, None
    hist = []
    min_lag = max(2, int(round(p.min_period / p.dt)))
    tol = np.asarray(p.draw_tol)
    throttle_e = None
    for n in range(steps + 1):
        t = n * p.dt
        d = float(np.hypot(ye[0] - yp[0], ye[1] - yp[1]))
        if n > 0:  # the state just reached, with the sound of the step that led to it
            cap, esc = game_over(d, yp[2], ye[2], throttle_e if p.throttle_sound else 0.0, p)
            if cap or esc:
                outcome = "capture" if cap else "escape"
        if outcome is None and n < steps:
            pstar, qstar, val, _, by_lp = nash_step(yp, ye, p, backend)
            lp += int(by_lp)
            i = int(rng.choice(ctl.size, p=pstar))
            j = int(rng.choice(ctl.size, p=qstar))
            u, dd = float(ctl[i]), float(ctl[j])
        else:
            u, dd, val = math.nan, math.nan, math.nan
        th = throttle_e if throttle_e is not None else dd  # t = 0: the sound of the first step
        th = th if p.throttle_sound else 0.0
        de = float(effective_distance(d, ye[2], th, p))
        ser["t"].append(t)
        ser["distance"].append(d)
        ser["effective_distance"].append(de)
        ser["speed_p"].append(float(yp[2]))
        ser["speed_e"].append(float(ye[2]))
        ser["u"].append(u)
        ser["d"].append(dd)
        ser["P_TP"].append(float(p_true_positive(de, p)))
        ser["P_TN"].append(float(1.0 - p_false_positive(yp[2], p)))
        ser["value"].append(val)
        if outcome is not None:
            break
        if n == steps:
            outcome, reason = "cycle", "time_limit"
            break
        # draw: the state comes back to an earlier one
        key = np.array([d, yp[2], ye[2]])
        if t >= p.settle:
            for m in range(len(hist) - min_lag, -1, -1):
                if np.all(np.abs(hist[m][1] - key) <= tol):
                    still = all(np.all(np.abs(h[1] - key) <= tol) for h in hist[m:])
                    outcome = "cycle"
                    reason = "fixed_point" if still else "recurrence"
                    period = None if still else t - hist[m][0]
                    break
            if outcome is not None:
                break
        hist.append((t, key))
        yp = evolve(yp, u, 0.0, p.pursuer, p.dt, p.substeps)
        ye = evolve(ye, dd, 0.0, p.evader, p.dt, p.substeps)
        if p.state == "lattice":  # the game as a chain on S: the state is a lattice node
            yp, ye = snap(yp, p.spacing(p.pursuer)), snap(ye, p.spacing(p.evader))
        throttle_e = dd
    series = {k: np.asarray(v, dtype=float) for k, v in ser.items()}
    return AcousticRun(p.alpha_e, outcome, float(series["t"][-1]), reason, period, lp, series)
