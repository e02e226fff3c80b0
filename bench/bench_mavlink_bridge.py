"""Benchmark of the MAVLink bridge on loopback: how fast a decision reaches the autopilot.

    .venv/bin/python bench/bench_mavlink_bridge.py [--cycles 15]

Runs the autopilot emulator in this process (TCP), the mavlink_bridge as its
own process, and a ROS probe; for each cycle it publishes one recharge_cmd
and times (monotonic clock, same process as the emulator):
* recharge_cmd -> NAV_RETURN_TO_LAUNCH at the emulator (ROS delivery, the
  bridge's 20 ms poll, TCP);
* touchdown (disarmed) -> BATTERY_RESET at the emulator (the next HEARTBEAT,
  0.2 s apart here, plus the poll);
* and the cycle from RTL to TAKEOFF, with 0.3 s of return and 0.3 s of landing.
Prints medians and the 90th percentile. Not a test: nothing here fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from mavlink_harness import Probe, bridge_args, free_port  # noqa: E402

from drone_energy.supervisor import Supervisor  # noqa: E402
from msg_adapters.mavlink_wire import mavlink2  # noqa: E402
from sim.autopilot_emulator import Emulator, EmulatorConfig  # noqa: E402


def wait(cond, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise TimeoutError("benchmark condition")
        time.sleep(0.002)


def quantiles(xs: list[float]) -> str:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(0.9 * len(xs)))]
    return f"median {statistics.median(xs) * 1000:7.1f} ms   p90 {p90 * 1000:7.1f} ms   max {xs[-1] * 1000:7.1f} ms"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=15)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "47")
    port = free_port()
    emu = Emulator(EmulatorConfig(tcp_port=port, seed=1, initial_level=30.0, step_period=100.0, rtl_duration=0.3,
                                  land_duration=0.3, takeoff_duration=0.3, heartbeat_period=0.2)).start()
    probe = Probe("/drone_bench")
    logs = tempfile.TemporaryDirectory(prefix="bench_mavlink_")
    sup = Supervisor(logs.name)  # its child dies with this process, even when it is SIGKILLed
    sup.start("mavlink_bridge", bridge_args("/drone_bench", f"tcp:127.0.0.1:{port}", resume="takeoff"))
    to_rtl, to_reset, whole = [], [], []
    try:
        wait(lambda: probe.diag().get("link_state") == "UP" and probe.cmd.get_subscription_count() > 0, 30)
        for i in range(args.cycles):
            emu.set_level(30.0)
            # the bridge screens commands against its latest reading: a full pack has no room for 40 %
            wait(lambda: probe.battery and probe.battery[-1].percentage < 0.5, 10)
            n = len(emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
            t0 = time.monotonic()
            probe.send(40.0)
            wait(lambda n=n: len(emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)) > n, 10)
            rtl_at = emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)[-1][0]
            wait(lambda i=i: len(emu.commands_of(mavlink2.MAV_CMD_NAV_TAKEOFF)) > i, 20)
            wait(lambda: probe.states and probe.states[-1] == "IDLE", 10)
            landed = [t for t, text in emu.events if text == "landed and disarmed"][-1] + emu.t0
            reset_at = emu.commands_of(mavlink2.MAV_CMD_BATTERY_RESET)[-1][0]
            to_rtl.append(rtl_at - t0)
            to_reset.append(reset_at - landed)
            whole.append(emu.commands_of(mavlink2.MAV_CMD_NAV_TAKEOFF)[-1][0] - rtl_at)
    finally:
        sup.stop_all()  # SIGINT, then SIGKILL of its group after the grace period
        logs.cleanup()
        probe.close()
        emu.stop()
    print(f"{len(to_rtl)} cycles on loopback (TCP), poll period 20 ms, autopilot HEARTBEAT every 0.2 s")
    print(f"recharge_cmd -> RTL at the autopilot:   {quantiles(to_rtl)}")
    print(f"disarmed -> BATTERY_RESET sent back:     {quantiles(to_reset)}")
    print(f"RTL -> TAKEOFF (0.6 s return + landing): {quantiles(whole)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
