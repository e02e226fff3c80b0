"""Missions from battery readings, whatever recorded them (no ROS, no log format here).

`series` cuts a vehicle's readings (`BatterySeries`) into missions on the
decision-step grid (`Flight`), with their charges; `charges` refines the
detected charges with the fitted model. The readers that make the series
from bags, dataflash and ULog files are adapters: `msg_adapters.logs`.
"""

from drone_energy.logs.series import MIN_JUMP, BatterySeries, Flight, flights

__all__ = ["MIN_JUMP", "BatterySeries", "Flight", "flights"]
