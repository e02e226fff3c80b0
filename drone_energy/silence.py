"""The silence failsafe, one rule for every controller (docs/guide/runtime.md "Steps, bad readings and the failsafe").

After `silence_steps` consecutive steps without a usable reading a drone can no longer track its
battery: it commands a charge to full (land and recharge now); one good reading ends it. Written
once for the per-drone controllers (`onboard.DroneController`, the pad client) on plain numbers and
for the vectorized evaluator (`evaluate.simulate`) on arrays: the same expressions serve both.
"""

from __future__ import annotations

from drone_energy.model import FULL


def silence_rule(missed_in_a_row, accepted, silence_steps: int, failsafe=False):
    """(steps in a row without a usable reading, whether the step is a failsafe step: forced, or
    `silence_steps` such steps in a row). Scalars or arrays alike (`accepted` a bool or bool array)."""
    missed = (missed_in_a_row + 1) * (1 - accepted)  # 0 after a usable reading, else one more
    return missed, failsafe | (missed >= silence_steps)


def failsafe_charge(mean):
    """The failsafe's command before the action bound: to full."""
    return FULL - mean
