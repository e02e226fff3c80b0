"""Charges found in the readings, refined with the fitted model, and the fit that goes with them.

`series.flights` finds charges without a model: a rise of more than
`min_jump` between consecutive readings. With noisy readings that misses
small charges and takes noise for charges, so `fit_flights` alternates:

1. fit the model (`fit.fit`; a detected charge has an unknown amount, the
   filter restarts from a flat prior there);
2. re-detect every flight that has no recorded commands with that model, by
   a forward pass of the filter that predicts each reading with no charge
   and flags a discontinuity just before a reading whose standardized
   innovation e_t = (y_t - m_t) / sqrt(P_t + sigma_eta^2) is beyond the
   threshold, then restarts from that reading (the recording is split
   there: the fit's filter restarts from a flat prior). Two tests, both on e_t:

   * a charge ("level jump"): e_t > `z` (low on purpose, see `Z`);
   * a jump the model cannot explain, in either direction ("level drop",
     or a "level jump" upwards: a gauge reset, a pack swap the log did not
     record): |e_t| > `Z_ROBUST` c, where c = 1.4826 MAD(e) is the robust
     scale of the flight's innovations under the model (1 when the model
     holds; below 1 when the jumps themselves inflated the fitted sigma_D,
     which is what lets the alternation find them: the MAD ignores them);

   each also at least `MIN_RISE` % points from its prediction (a smooth
   gauge's tiny predictive SD must not make rounding a discontinuity). The
   log's own events (landings, battery resets, swaps) stay flagged;

until the flagged steps (almost) no longer change (at most `rounds` fits). The
amounts the replay needs are re-estimated with the fitted Dbar.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from drone_energy import fit as fitting
from drone_energy.logs.series import Flight, estimate_amounts
from drone_energy.mission import arrays
from drone_energy.model import ModelParams

#: One-sided threshold on the standardized innovation for a charge. Low on purpose: a false alarm
#: only costs the fit one reading's information, a missed charge biases Dbar and sigma_D (and a
#: higher threshold, judged with a first fit's inflated sigma_D, misses ever more: measured).
Z = 2.5
#: A charge raises the reading at least this much above its prediction (% points); a drop lowers it as much.
MIN_RISE = 2.5
#: Two-sided threshold, in robust scales c = 1.4826 MAD of the innovations, for a jump the model cannot
#: explain (a false alarm rate of 5e-4 per reading when the innovations are N(0, 1); 4.0 missed a 12 %
#: drop on a sigma_eta = 2 gauge: measured, test/test_resets.py).
Z_ROBUST = 3.5
#: Kinds the detection finds (and may drop again); every other kind comes from the log itself.
DETECTED = ("level jump", "level drop")


def robust_scale(e: np.ndarray) -> float:
    """1.4826 x the median absolute deviation of the finite values (the SD for normal data; NaN if none)."""
    e = e[np.isfinite(e)]
    if e.size == 0:
        return math.nan
    return float(1.4826 * np.median(np.abs(e - np.median(e))))


def detect(y: np.ndarray, p: ModelParams, z: float = Z) -> dict[int, str]:
    """Steps at which a discontinuity of unknown amount explains the next reading's jump, and its kind."""
    _, e = _scan(y, p, z, math.inf)
    c = robust_scale(e)
    found, _ = _scan(y, p, z, Z_ROBUST * c if math.isfinite(c) and c > 0 else math.inf)
    return found


def _scan(y: np.ndarray, p: ModelParams, z: float, z_robust: float) -> tuple[dict[int, str], np.ndarray]:
    """One forward pass: the flagged steps, and the standardized innovations (NaN where none)."""
    r = p.sd_observation**2
    q = p.sd_consumption**2
    mean, var = float(p.initial_mean), float(p.initial_sd**2)
    last_seen = -1
    out: dict[int, str] = {}
    e = np.full(y.size, math.nan)
    for t, yt in enumerate(y):
        if t > 0:
            mean, var = mean - p.mean_consumption, var + q
        if not math.isfinite(yt):
            continue
        s = var + r
        v = yt - mean
        if last_seen >= 0:
            e[t] = v / math.sqrt(s)
        up = e[t] > min(z, z_robust) and v > MIN_RISE
        down = e[t] < -z_robust and v < -MIN_RISE
        if up or down:
            out[t - 1] = "level jump" if up else "level drop"  # anywhere since the last reading: the same likelihood
            mean, var = float(yt), r
        else:
            k = var / s
            mean, var = mean + k * v, var * r / s
        last_seen = t
    return out, e


def redetect(f, p: ModelParams, z: float = Z):
    """The flight with its charges detected anew under p (a flight with recorded commands is kept)."""
    if not isinstance(f, Flight) or f.commanded:
        return f  # a belief mission or recorded commands: the charges are known
    y = f.readings()
    events = {k: v for k, v in f.kinds.items() if v not in DETECTED}
    kinds = {**detect(y, p, z), **events}
    return replace(f, estimated=estimate_amounts(y, kinds, p.mean_consumption), kinds=dict(sorted(kinds.items())))


def fit_flights(flights: list, base: ModelParams | None = None, z: float = Z, rounds: int = 6,
                settle: float = 0.002) -> tuple[fitting.Fit, list[Flight], int]:
    """(fit, missions with their charges as finally detected, fits done).

    `flights`: Flights and belief missions (`mission.Mission`, kept as they are).

    Stops when a re-detection changes at most `settle` x readings flagged steps
    (the last flips are readings at the threshold, which move the estimates by
    far less than their SEs).
    """
    current = list(flights)
    f = fitting.fit(*arrays(current), base=base)
    n = 1
    while n < rounds and any(isinstance(x, Flight) and not x.commanded for x in current):
        nxt = [redetect(x, f.params, z) for x in current]
        changed = sum(len(set(a.kinds) ^ set(b.kinds)) for a, b in zip(nxt, current, strict=True))
        current = nxt
        if changed <= settle * f.readings:
            break  # (about) the same charges: only the amounts take the fitted Dbar
        f = fitting.fit(*arrays(current), base=base)
        n += 1
    return f, current, n
