"""The process supervisor: staggered SIGINT, SIGKILL after a grace period, no orphans, /dev/shm clean-up.

Plain child processes for the signal logic and real rclpy participants (localhost
discovery and a Fast DDS discovery server) for the shared-memory files.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from drone_energy.supervisor import SHM_DIR, Supervisor, _bases_in_use, _shm_base, pid_alive, start_discovery_server

HERE = Path(__file__).resolve().parent
PARTICIPANT = str(HERE / "rclpy_participant.py")


_pid_alive = pid_alive


SIGINT_CHILD = textwrap.dedent("""
    import signal, sys, time
    def on_int(signum, frame):
        with open(sys.argv[1], "a") as f:
            f.write(f"{time.monotonic()}\\n")
        sys.exit(0)
    signal.signal(signal.SIGINT, on_int)
    print("up", flush=True)
    while True:
        time.sleep(1)
""")

STUBBORN_CHILD = textwrap.dedent("""
    import signal, subprocess, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    code = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)"
    grandchild = subprocess.Popen([sys.executable, "-c", code])
    print(grandchild.pid, flush=True)
    while True:
        time.sleep(1)
""")


def test_stop_all_sends_staggered_sigint(tmp_path, wait_until):
    stamps = tmp_path / "stamps"
    with Supervisor(tmp_path / "logs", grace=5.0, stagger=0.05) as sup:
        kids = [sup.start(f"c{i}", [sys.executable, "-c", SIGINT_CHILD, str(stamps)]) for i in range(5)]
        wait_until(lambda: all("up" in k.log_path.read_text() for k in kids), what="children up")
        report = sup.stop_all()
    assert report.killed == []
    assert all(code == 0 for code in report.returncodes.values())
    assert len(stamps.read_text().split()) == 5  # every child got its SIGINT and left on it
    # When the signals were sent (a loaded machine may delay when each child handles its own).
    sent = sorted(k.sigint_sent for k in kids)
    gaps = [b - a for a, b in zip(sent, sent[1:], strict=False)]
    assert min(gaps) >= 0.045, gaps  # 50 ms apart, never all at once


def test_sigkill_after_grace_takes_the_process_group(tmp_path, wait_until):
    with Supervisor(tmp_path / "logs", grace=0.5) as sup:
        child = sup.start("stubborn", [sys.executable, "-c", STUBBORN_CHILD])
        grandchild = int(wait_until(lambda: child.log_path.read_text().strip(), what="grandchild pid"))
        report = sup.stop_all()
    assert report.killed == ["stubborn"]
    assert report.returncodes["stubborn"] == -signal.SIGKILL
    wait_until(lambda: not _pid_alive(grandchild), timeout=5, what="grandchild gone")


def test_children_die_with_a_killed_supervisor(tmp_path, wait_until):
    """kill -9 of the runner itself: PR_SET_PDEATHSIG still takes the children down."""
    runner = textwrap.dedent(f"""
        import sys, time
        from drone_energy.supervisor import Supervisor
        sup = Supervisor({str(tmp_path / 'logs')!r})
        kids = [sup.start(f"k{{i}}", [sys.executable, "-c", "import time; time.sleep(600)"]) for i in range(3)]
        print(" ".join(str(k.pid) for k in kids), flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", runner], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 3 and all(_pid_alive(p) for p in pids)
        proc.kill()
        proc.wait(timeout=10)
        wait_until(lambda: not any(_pid_alive(p) for p in pids), timeout=10, what="children gone")
    finally:
        proc.kill()
        proc.wait()


def test_sigterm_to_runner_stops_children_in_order(tmp_path, wait_until):
    stamps = tmp_path / "stamps"
    runner = textwrap.dedent(f"""
        import sys, time
        from drone_energy.supervisor import Supervisor, Terminated, terminate_raises
        with terminate_raises():
            try:
                with Supervisor({str(tmp_path / 'logs')!r}, grace=5) as sup:
                    kids = [sup.start(f"k{{i}}", [sys.executable, "-c", {SIGINT_CHILD!r}, {str(stamps)!r}])
                            for i in range(3)]
                    print(" ".join(str(k.pid) for k in kids), flush=True)
                    time.sleep(600)
            except Terminated:
                print("terminated", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", runner], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        wait_until(lambda: all((tmp_path / "logs" / f"k{i}.log").read_text() for i in range(3)), what="children up")
        proc.send_signal(signal.SIGTERM)
        assert proc.stdout.readline().strip() == "terminated"
        assert proc.wait(timeout=10) == 0
    finally:
        proc.kill()
        proc.wait()
    assert not any(_pid_alive(p) for p in pids)
    assert len(stamps.read_text().split()) == 3  # each got SIGINT (not the pdeathsig SIGTERM)


def _shm_names() -> set[str]:
    return {p.name for p in SHM_DIR.iterdir()} if SHM_DIR.is_dir() else set()


def _run_participants(tmp_path, wait_until, env=None, n=3):
    with Supervisor(tmp_path / "logs", grace=10.0) as sup:
        kids = [sup.start(f"p{i}", [sys.executable, PARTICIPANT, f"p{i}", str(n)], env=env) for i in range(n)]
        wait_until(lambda: all("READY" in k.log_path.read_text() for k in kids), timeout=30,
                   what=f"{n} rclpy participants discovering each other")
        sup.sample()
        ours = set(sup.shm_seen)
        sup.kill(kids[0])  # a SIGKILLed participant leaves its shared memory behind
        report = sup.stop_all()
    return sup, kids, ours, report


def test_rclpy_participants_stop_and_shm_is_cleaned(tmp_path, wait_until):
    sup, kids, ours, report = _run_participants(tmp_path, wait_until)
    assert kids[0].killed
    assert report.killed == []  # the others left on SIGINT within the grace period
    assert all(report.returncodes[k.name] == 0 for k in kids[1:]), [k.log_tail() for k in kids]
    segments = {n for n in ours if n.startswith("fastrtps_") and not n.startswith("fastrtps_port") and "_el" not in n}
    assert segments, ours  # Fast DDS shared memory was in use, so the check below means something
    # What is left of ours is only what another live process (another run) still uses, e.g. a shared fastrtps_port70xx.
    left = {n for n in ours & _shm_names() if _shm_base(n) not in _bases_in_use()}
    assert not left, f"left in /dev/shm: {sorted(left)}"
    assert set(report.shm_removed) & segments  # the killed participant's segment was ours to remove


def test_discovery_server_mode(tmp_path, wait_until):
    with Supervisor(tmp_path / "logs") as sup:
        server, address = start_discovery_server(sup)
        env = {**os.environ, "ROS_DISCOVERY_SERVER": address}
        kids = [sup.start(f"p{i}", [sys.executable, PARTICIPANT, f"p{i}", "3"], env=env) for i in range(3)]
        wait_until(lambda: all("READY" in k.log_path.read_text() for k in kids), timeout=30,
                   what="participants discovering each other through the server")
        assert server.alive()
        report = sup.stop_all()
    assert report.killed == []
    assert not server.alive()


def test_children_stop_on_sigint_even_when_the_supervisor_ignores_it(tmp_path, wait_until):
    """A shell starts background jobs with SIGINT ignored; children must not inherit that."""
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with Supervisor(tmp_path / "logs", grace=5.0) as sup:
            child = sup.start("sleeper", [sys.executable, "-c", "print('up', flush=True); import time; time.sleep(600)"])
            wait_until(lambda: "up" in child.log_path.read_text(), what="child up")
            report = sup.stop_all()
    finally:
        signal.signal(signal.SIGINT, old)
    assert report.killed == []
    assert report.returncodes["sleeper"] in (-signal.SIGINT, 1)  # KeyboardInterrupt, not SIGKILL


@pytest.mark.parametrize("sig, exc", [(signal.SIGTERM, "Terminated"), (signal.SIGINT, "KeyboardInterrupt")])
def test_a_signal_during_an_ignored_exception_context_still_stops(sig, exc):
    """A SIGTERM or SIGINT whose handler runs where Python swallows exceptions (a __del__, an at-fork hook such as
    logging's, run after every fork of a child) must not be lost: `test_sigterm_removes_the_hosts` saw the
    runner fly its whole mission after "Exception ignored in: <function _releaseLock>"."""
    import time

    from drone_energy import supervisor

    class SignalsInDel:
        def __del__(self) -> None:
            os.kill(os.getpid(), sig)
            for _ in range(1000):  # the handler runs at one of these bytecodes, inside __del__
                pass

    expected = supervisor.Terminated if exc == "Terminated" else KeyboardInterrupt
    with pytest.raises(expected), supervisor.terminate_raises():
        SignalsInDel()  # dropped at once: __del__ runs now
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            pass


@pytest.mark.parametrize("sig, exc", [(signal.SIGTERM, "Terminated"), (signal.SIGINT, "KeyboardInterrupt")])
def test_a_signal_inside_the_unraisable_hook_still_stops(sig, exc):
    """The re-sent signal may itself be handled inside terminate_raises' unraisable hook (its Timer.start() waits on
    a lock: on a loaded machine the 10 ms timer fired there, and the test above failed 2 runs in 50 with "Exception
    ignored in sys.unraisablehook ... KeyboardInterrupt"); an exception raised there is lost, the hook is not called
    for it. Made certain here: the hook it chains to (for an ordinary unraisable error) receives the signal."""
    import time

    from drone_energy import supervisor

    def signalling_hook(info) -> None:
        os.kill(os.getpid(), sig)
        for _ in range(1000):  # the handler runs here, with terminate_raises' hook on the stack
            pass

    class FailsInDel:
        def __del__(self) -> None:
            raise ValueError("an ordinary error in __del__")

    expected = supervisor.Terminated if exc == "Terminated" else KeyboardInterrupt
    old, sys.unraisablehook = sys.unraisablehook, signalling_hook
    try:
        with pytest.raises(expected), supervisor.terminate_raises():
            FailsInDel()  # __del__ fails at once: terminate_raises' hook passes it to signalling_hook
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                pass
    finally:
        sys.unraisablehook = old
