"""Clip layout and interpolation operators (static numpy, built once per TimingConfig).

A clip is built from three keyframes (joint angles; the root follows from the
support foot, robot.py):

  K0  stand: the `home` pose
  K1  weight shifted: CoM over the support foot, both feet still down
  K2  reach: floating foot at its target, CoM over the support foot

The *approach* A = frames 0..nA (K0 -> K1 over `shift` s, K1 -> K2 over `reach` s)
is the only part that is solved; the clip is

  stand (K0) | A | hold (K2) | A reversed (return, shift back) | stand (K0)

so the return mirrors the approach in time and every frame of the clip is a frame
of A. Between keyframes the joints follow a minimum-jerk blend
s(u) = 10u^3 - 15u^4 + 6u^5 (zero velocity and acceleration at every keyframe), plus
a correction delta(t) that is a cubic Hermite spline through collocation knots
(delta = 0 at K0, K1, K2; Catmull-Rom tangents inside, zero tangents at the keyframes,
so the body is at rest at each keyframe and the two transitions are independent).
The IK optimises K1, K2 and the interior knot values of delta together; the whole-body
costs are evaluated at the knots, and `checks.py` verifies every frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ressafe_jax.motions.config import TimingConfig

PHASES = ("stand", "shift", "reach", "hold", "return", "shift_back", "stand_end")


def min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def hermite_matrix(knot_t: np.ndarray, t: np.ndarray, stops=()) -> np.ndarray:
    """[len(t), len(knot_t)] linear operator: values at the knots -> cubic Hermite
    spline at times t, Catmull-Rom tangents at interior knots, zero tangents at both ends
    and at the knots listed in `stops`."""
    n = len(knot_t)
    out = np.zeros((len(t), n))
    for j in range(n):
        v = np.zeros(n)
        v[j] = 1.0
        m = np.zeros(n)
        for i in range(1, n - 1):
            if i not in stops:
                m[i] = (v[i + 1] - v[i - 1]) / (knot_t[i + 1] - knot_t[i - 1])
        seg = np.clip(np.searchsorted(knot_t, t, side="right") - 1, 0, n - 2)
        t0, t1 = knot_t[seg], knot_t[seg + 1]
        h = t1 - t0
        u = (t - t0) / h
        h00 = 2 * u ** 3 - 3 * u ** 2 + 1
        h10 = u ** 3 - 2 * u ** 2 + u
        h01 = -2 * u ** 3 + 3 * u ** 2
        h11 = u ** 3 - u ** 2
        out[:, j] = h00 * v[seg] + h10 * h * m[seg] + h01 * v[seg + 1] + h11 * h * m[seg + 1]
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Timeline:
    fps: float
    n_shift: int  # frames of the shift transition (A frame n_shift is K1)
    n_reach: int  # frames of the reach transition (A frame nA is K2)
    n_stand: int
    n_hold: int
    knot_frames: np.ndarray  # [nK] A-frame index of every knot, K0 first, K2 last
    key_knots: tuple  # knot positions of (K0, K1, K2) in knot_frames
    base: np.ndarray  # [nA+1, 3] min-jerk weights of (K0, K1, K2) per A frame
    correction: np.ndarray  # [nA+1, nK] Hermite operator, knot deltas -> A frames
    clip_index: np.ndarray  # [F] A-frame index of every clip frame
    phase_start: np.ndarray  # [7] first clip frame of each of PHASES

    @property
    def n_approach(self) -> int:
        return self.n_shift + self.n_reach  # nA; A has nA + 1 frames

    @property
    def num_frames(self) -> int:
        return len(self.clip_index)

    @property
    def interior_knots(self) -> np.ndarray:
        """Positions in knot_frames of the knots whose delta is optimised."""
        return np.array([i for i in range(len(self.knot_frames)) if i not in self.key_knots], int)

    @property
    def solved_knots(self) -> np.ndarray:
        """Knots whose costs are evaluated (all but K0, which is fixed at home)."""
        return np.arange(1, len(self.knot_frames))

    def knot_phase(self) -> np.ndarray:
        """Per knot: 0 = K0, 1 = inside shift, 2 = K1, 3 = inside reach, 4 = K2."""
        f = self.knot_frames
        ph = np.where(f < self.n_shift, 1, 3)
        ph[f == 0], ph[f == self.n_shift], ph[f == self.n_approach] = 0, 2, 4
        return ph


def make_timeline(cfg: TimingConfig) -> Timeline:
    n_shift = int(round(cfg.shift * cfg.fps))
    n_reach = int(round(cfg.reach * cfg.fps))
    n_stand = int(round(cfg.stand * cfg.fps))
    n_hold = int(round(cfg.hold * cfg.fps))
    for name, n in (("shift", n_shift), ("reach", n_reach), ("hold", n_hold)):
        if n < 1:
            raise ValueError(f"timing.{name}: must be at least one frame at {cfg.fps} fps")
    if n_stand < 0 or cfg.knots_shift < 0 or cfg.knots_reach < 0:
        raise ValueError("timing: stand and knot counts must be >= 0")
    if cfg.knots_shift >= n_shift or cfg.knots_reach >= n_reach:
        raise ValueError("timing: more knots than frames in a transition")
    nA = n_shift + n_reach
    knots = [0]
    knots += [int(round(n_shift * i / (cfg.knots_shift + 1)))
              for i in range(1, cfg.knots_shift + 1)]
    knots += [n_shift]
    knots += [n_shift + int(round(n_reach * i / (cfg.knots_reach + 1)))
              for i in range(1, cfg.knots_reach + 1)]
    knots += [nA]
    knots = np.array(knots)
    if len(np.unique(knots)) != len(knots):
        raise ValueError("timing: knots collide; use fewer knots or longer transitions")
    key_knots = (0, 1 + cfg.knots_shift, len(knots) - 1)

    k = np.arange(nA + 1)
    base = np.zeros((nA + 1, 3))
    s = min_jerk(k[: n_shift + 1] / n_shift)
    base[: n_shift + 1, 0], base[: n_shift + 1, 1] = 1 - s, s
    s = min_jerk((k[n_shift + 1:] - n_shift) / n_reach)
    base[n_shift + 1:, 1], base[n_shift + 1:, 2] = 1 - s, s
    # zero tangent at K1 too: the body stops there (min-jerk base) and the two transitions'
    # corrections stay independent (a Catmull-Rom tangent at K1 let the reach knots lift the
    # floating foot ~4 mm before the end of the weight shift, measured)
    correction = hermite_matrix(knots.astype(float), k.astype(float), stops=key_knots)

    A = list(range(nA + 1))
    clip = [0] * n_stand + A + [nA] * (n_hold - 1) + A[::-1] + [0] * n_stand
    # phase starts: stand, shift, reach, hold, return, shift back, final stand
    s0 = n_stand
    starts = [0, s0, s0 + n_shift, s0 + nA, s0 + nA + n_hold, s0 + nA + n_hold + n_reach,
              s0 + 2 * nA + n_hold + 1]
    return Timeline(fps=float(cfg.fps), n_shift=n_shift, n_reach=n_reach, n_stand=n_stand,
                    n_hold=n_hold, knot_frames=knots, key_knots=key_knots, base=base,
                    correction=correction, clip_index=np.array(clip), phase_start=np.array(starts))
