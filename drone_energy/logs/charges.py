"""Charges found in the readings, refined with the fitted model, and the fit that goes with them.

`series.flights` finds charges without a model: a rise of more than
`min_jump` between consecutive readings. With noisy readings that misses
small charges and takes noise for charges, so `fit_flights` alternates:

1. fit the model (`fit.fit`; a detected charge has an unknown amount, the
   filter restarts from a flat prior there);
2. re-detect every flight that has no recorded commands with that model, by
   a forward pass of the filter that predicts each reading with no charge
   and flags a charge just before a reading whose standardized innovation
   exceeds `z` (a one-sided test: a charge only raises the level) and that
   lies at least `MIN_RISE` % points above its prediction (a smooth gauge's
   tiny predictive SD must not make rounding a charge), then
   restarts from that reading; the log's own events (landings, battery
   resets) stay flagged;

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
#: A charge raises the reading at least this much above its prediction (% points).
MIN_RISE = 2.5


def detect(y: np.ndarray, p: ModelParams, z: float = Z) -> list[int]:
    """Steps at which a charge of unknown amount explains the next reading's jump."""
    r = p.sd_observation**2
    q = p.sd_consumption**2
    mean, var = float(p.initial_mean), float(p.initial_sd**2)
    last_seen = -1
    out: list[int] = []
    for t, yt in enumerate(y):
        if t > 0:
            mean, var = mean - p.mean_consumption, var + q
        if not math.isfinite(yt):
            continue
        s = var + r
        if last_seen >= 0 and (yt - mean) / math.sqrt(s) > z and yt - mean > MIN_RISE:
            out.append(t - 1)  # anywhere between the last reading and this one: the likelihood is the same
            mean, var = float(yt), r
        else:
            k = var / s
            mean, var = mean + k * (yt - mean), var * r / s
        last_seen = t
    return out


def redetect(f, p: ModelParams, z: float = Z):
    """The flight with its charges detected anew under p (a flight with recorded commands is kept)."""
    if not isinstance(f, Flight) or f.commanded:
        return f  # a belief mission or recorded commands: the charges are known
    y = f.readings()
    events = {k: v for k, v in f.kinds.items() if v != "level jump"}
    kinds = {**{k: "level jump" for k in detect(y, p, z)}, **events}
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
