"""Child processes that never outlive the run: start, watch, stop, clean up.

No ROS import: the supervisor manages any program (ROS nodes, the Fast DDS
discovery server, plain test children).

* Every child runs in its own session (so a terminal Ctrl-C reaches only the
  supervisor, which then stops the children in order), writes to its own log
  file, and asks the kernel for SIGTERM if the supervisor dies without
  cleaning up (PR_SET_PDEATHSIG), so even `kill -9` of the runner leaves no
  orphan.
* `stop_all` sends SIGINT to the children one by one, `stagger` seconds
  apart (Fast DDS can deadlock when many participants leave at the same
  moment), waits up to `grace` seconds, then SIGKILLs the stragglers (and
  their process groups) by PID.
* Fast DDS shared-memory files (/dev/shm/fastrtps_*, sem.fastrtps_*) that the
  children mapped are noted while they run; after the stop, those that no live
  process still maps or holds open are removed (a SIGKILLed participant leaves
  them behind, and later runs then log "Failed init_port").
* CPU seconds and RSS/PSS of each child are read through psutil for the
  scaling study. The Fast DDS file scan reads /proc/<pid>/maps itself: psutil's
  `memory_maps` parses the much longer smaps of every process on the machine.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import psutil

SHM_DIR = Path("/dev/shm")
_SHM_RE = re.compile(r"^(?:sem\.)?(fastrtps_[0-9A-Za-z]+?)(?:_el|_mutex)?$")
_PR_SET_PDEATHSIG = 1


try:  # looked up once here: the preexec_fn below must not dlopen in a forked child of a threaded process
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: the supervisor's own teardown still applies
    _prctl = None


def _die_with_parent() -> None:
    """preexec_fn: the kernel sends SIGTERM to the child when its parent dies.

    SIGINT and SIGTERM are reset to their defaults: a supervisor started in the
    background (where the shell ignores SIGINT) must not pass that on, or the
    children would ignore the stop signal.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError, OSError):
            signal.signal(sig, signal.SIG_DFL)
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


@dataclass
class ProcStats:
    """One process's CPU seconds (user + system), RSS and PSS in MiB."""

    cpu_seconds: float
    rss_mib: float
    pss_mib: float


def pid_alive(pid: int) -> bool:
    """True while `pid` runs; a zombie (exited, not yet reaped) counts as gone."""
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False
    except psutil.AccessDenied:
        return True


def proc_stats(pid: int) -> ProcStats | None:
    """CPU and memory of a live process (None if it is gone), through psutil."""
    try:
        p = psutil.Process(pid)
        with p.oneshot():
            cpu = p.cpu_times()
            mem = p.memory_full_info()  # PSS: Linux, from /proc/<pid>/smaps_rollup
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None
    return ProcStats(cpu.user + cpu.system, mem.rss / 2**20, getattr(mem, "pss", 0.0) / 2**20)


@dataclass
class Child:
    name: str
    argv: list[str]
    popen: subprocess.Popen
    log_path: Path
    started: float
    stats: ProcStats | None = None  # last sample while alive
    peak_rss_mib: float = 0.0
    peak_pss_mib: float = 0.0
    killed: bool = False  # needed SIGKILL
    sigint_sent: float | None = None  # monotonic time stop_all signalled it

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


@dataclass
class StopReport:
    returncodes: dict[str, int | None] = field(default_factory=dict)
    killed: list[str] = field(default_factory=list)  # needed SIGKILL after the grace period
    shm_removed: list[str] = field(default_factory=list)
    seconds: float = 0.0


def shm_files_of(pid: int) -> set[str]:
    """Fast DDS shared-memory file names (in /dev/shm) a process maps or holds open."""
    names: set[str] = set()
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
            path = line.rsplit(None, 1)[-1] if "/dev/shm/" in line else ""
            if "/dev/shm/" in path:
                names.add(path.split("/dev/shm/", 1)[1].removesuffix(" (deleted)"))
    with contextlib.suppress(OSError):
        for fd in os.listdir(f"/proc/{pid}/fd"):
            with contextlib.suppress(OSError):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("/dev/shm/"):
                    names.add(target[len("/dev/shm/"):])
    return {n for n in names if _SHM_RE.match(n)}


def _shm_base(name: str) -> str | None:
    m = _SHM_RE.match(name)
    return m.group(1) if m else None


def _bases_in_use(exclude: Iterable[int] = ()) -> set[str]:
    """Bases of the Fast DDS files any live process (other than `exclude`) maps or holds open."""
    skip = set(exclude) | {os.getpid()}
    used: set[str] = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) not in skip:
            used |= {b for b in map(_shm_base, shm_files_of(int(entry))) if b}
    return used


def remove_shm(bases: Iterable[str], shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the files of these Fast DDS bases that no live process uses; returns the names removed.

    A base is left alone if any process maps one of its files, holds one open, or
    holds the lock on its `_el` file (a live Fast DDS participant does).
    """
    bases = set(bases)
    if not bases:
        return []
    in_use = _bases_in_use()
    removed: list[str] = []
    for base in sorted(bases - in_use):
        lock = shm_dir / f"{base}_el"
        handle: IO[str] | None = None
        try:
            if lock.exists():
                handle = open(lock)  # noqa: SIM115 - closed below
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            if handle:
                handle.close()
            continue  # someone holds the lock: the base is alive
        try:
            for name in (base, f"{base}_el", f"sem.{base}_mutex"):
                try:
                    (shm_dir / name).unlink()
                    removed.append(name)
                except FileNotFoundError:
                    pass
                except OSError as exc:
                    if exc.errno != errno.ENOENT:
                        raise
        finally:
            if handle:
                handle.close()
    return removed


class Supervisor:
    """The children of one run. Use as a context manager: leaving it always stops them."""

    def __init__(self, log_dir: str | Path | None = None, grace: float = 10.0, stagger: float = 0.05,
                 clean_shm: bool = True, place: Callable[[str], Sequence[str]] | None = None) -> None:
        """`place(name)`: the command prefix a child of that name starts under (e.g. `ip netns exec <ns>`
        for a simulated host, swarm/hosts.py); it must exec the program, so the child keeps its pid."""
        self.place = place
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="drone_energy_swarm_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.grace = grace
        self.stagger = stagger
        self.clean_shm = clean_shm
        self.children: list[Child] = []
        self.shm_seen: set[str] = set()
        self._sampled_at = -math.inf
        self.last_stop: StopReport | None = None

    # ------------------------------------------------------------------ start

    def start(self, name: str, argv: list[str], env: Mapping[str, str] | None = None,
              cwd: str | Path | None = None, pass_fds: Iterable[int] = ()) -> Child:
        """Start `argv` with exactly `env` (None: this process's), its output in the child's log;
        `pass_fds` stay open in the child (e.g. a socketpair end)."""
        if any(c.name == name and c.alive() for c in self.children):
            raise ValueError(f"a child named {name!r} is already running")
        argv = [*(self.place(name) if self.place else ()), *argv]
        log_path = self.log_dir / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', name)}.log"
        log = open(log_path, "ab")  # noqa: SIM115 - the child owns it; closed after Popen
        try:
            popen = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                env=dict(env) if env is not None else None, cwd=cwd, pass_fds=tuple(pass_fds),
                start_new_session=True, preexec_fn=_die_with_parent,  # noqa: PLW1509 - only prctl
            )
        finally:
            log.close()
        child = Child(name, list(argv), popen, log_path, time.monotonic())
        self.children.append(child)
        # Who was started, for anyone checking afterwards that nothing outlived the run.
        with open(self.log_dir / "children.tsv", "a") as f:
            f.write(f"{popen.pid}\t{name}\n")
        return child

    def get(self, name: str) -> Child:
        for c in reversed(self.children):
            if c.name == name:
                return c
        raise KeyError(name)

    def running(self) -> list[Child]:
        return [c for c in self.children if c.alive()]

    def exited(self) -> list[Child]:
        return [c for c in self.children if not c.alive()]

    # ------------------------------------------------------------------ watch

    def sample(self, every: float = 0.0) -> None:
        """Note each live child's Fast DDS files and CPU/memory (call now and then, and before stopping).

        `every` > 0: do nothing if the last sample is more recent than that (s). A sample reads each child's
        /proc smaps_rollup, maps and fds: every 0.05 s over 12 children it was a fifth of a 500-drone run's CPU."""
        now = time.monotonic()
        if every > 0 and now - self._sampled_at < every:
            return
        self._sampled_at = now
        for c in self.running():
            self.shm_seen |= shm_files_of(c.pid)
            st = proc_stats(c.pid)
            if st is not None:
                c.stats = st
                c.peak_rss_mib = max(c.peak_rss_mib, st.rss_mib)
                c.peak_pss_mib = max(c.peak_pss_mib, st.pss_mib)

    def wait_until(self, cond: Callable[[], object], timeout: float, what: str, interval: float = 0.05,
                   watch: Iterable[Child] | None = None) -> object:
        """Poll `cond` until truthy; fail early (RuntimeError) if a watched child exits."""
        deadline = time.monotonic() + timeout
        watch = list(watch) if watch is not None else None
        while True:
            value = cond()
            if value:
                return value
            for c in watch if watch is not None else ():
                if not c.alive():
                    raise RuntimeError(f"{c.name} exited with code {c.popen.returncode} while waiting for {what}:\n"
                                       f"{c.log_tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {what}")
            time.sleep(interval)

    # ------------------------------------------------------------------- stop

    def stop(self, child: Child, sig: int = signal.SIGINT, timeout: float | None = None) -> int | None:
        """Stop one child: `sig`, wait, then SIGKILL its group by PID."""
        self.sample()
        if child.alive():
            with contextlib.suppress(ProcessLookupError):
                child.popen.send_signal(sig)
            try:
                child.popen.wait(timeout=self.grace if timeout is None else timeout)
            except subprocess.TimeoutExpired:
                self._kill(child)
        self._reap_group(child)
        return child.popen.returncode

    def kill(self, child: Child) -> int | None:
        """SIGKILL one child now (fault injection)."""
        self.sample()
        self._kill(child)
        return child.popen.returncode

    def _kill(self, child: Child) -> None:
        child.killed = child.alive()
        for target in (lambda: os.killpg(child.pid, signal.SIGKILL), lambda: os.kill(child.pid, signal.SIGKILL)):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                target()
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.popen.wait(timeout=10)

    @staticmethod
    def _reap_group(child: Child) -> None:
        # Grandchildren that outlived the child itself (its session) get SIGKILL too.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.pid, signal.SIGKILL)

    def stop_all(self, order: Iterable[Child] | None = None) -> StopReport:
        """SIGINT every live child, `stagger` s apart, then SIGKILL what is left after `grace` s."""
        start = time.monotonic()
        self.sample()
        report = StopReport()
        children = list(order) if order is not None else list(reversed(self.children))
        live = [c for c in children if c.alive()]
        for i, c in enumerate(live):
            if i:
                time.sleep(self.stagger)
            with contextlib.suppress(ProcessLookupError):
                c.popen.send_signal(signal.SIGINT)
                c.sigint_sent = time.monotonic()
        deadline = time.monotonic() + self.grace
        for c in live:
            try:
                c.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._kill(c)
                report.killed.append(c.name)
        for c in self.children:
            self._reap_group(c)
            report.returncodes[c.name] = c.popen.returncode
        if self.clean_shm:
            report.shm_removed = self.cleanup_shm()
        report.seconds = time.monotonic() - start
        self.last_stop = report
        return report

    def cleanup_shm(self) -> list[str]:
        """Remove the Fast DDS files our children used that nobody uses any more."""
        bases = {b for b in map(_shm_base, self.shm_seen) if b}
        return remove_shm(bases)

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


# ---------------------------------------------------------------- signals


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM/SIGHUP so that `finally` teardown runs."""


@contextlib.contextmanager
def terminate_raises() -> Iterable[None]:
    """Turn SIGTERM and SIGHUP into `Terminated`, and SIGINT into KeyboardInterrupt.

    SIGINT is set explicitly: a shell starts background jobs with SIGINT ignored,
    and a runner must still stop (and tear down) on it.
    """
    def resend(signum: int) -> None:
        # From another thread 10 ms later: the handler runs once more, at a bytecode of the main thread then
        t = threading.Timer(0.01, os.kill, (os.getpid(), signum))
        t.daemon = True  # a re-send still pending at exit must not hold the interpreter
        t.start()

    def handler(signum: int, frame) -> None:
        if _on_stack(frame, unraisable.__code__):
            # Inside our own hook (its Timer.start() waits on a lock: the re-sent signal of a loaded machine
            # lands there) an exception is lost as "Exception ignored in sys.unraisablehook", and the hook is
            # not called for it: signal again rather than raise
            resend(signum)
            return
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(signal.Signals(signum).name)

    def unraisable(info) -> None:
        # The handler ran where Python swallows exceptions (a __del__; an at-fork hook: logging's runs after
        # every fork of a child) and the Terminated was lost: signal again (`resend`), so that the handler runs
        # once more, by then in ordinary code, where the exception propagates (were it swallowed again, this
        # repeats). Not from here: the handler would run inside this hook.
        exc = info.exc_value
        if isinstance(exc, (Terminated, KeyboardInterrupt)):
            resend(signal.Signals[str(exc)] if isinstance(exc, Terminated) else signal.SIGINT)
        else:
            old_hook(info)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    old[signal.SIGINT] = signal.signal(signal.SIGINT, handler)
    old_hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield
    finally:
        sys.unraisablehook = old_hook
        for s, h in old.items():
            signal.signal(s, h)


def _on_stack(frame, code) -> bool:
    """`code` runs in `frame` or one of its callers."""
    while frame is not None:
        if frame.f_code is code:
            return True
        frame = frame.f_back
    return False


# ------------------------------------------------------- discovery server


def venv_bin(program: str) -> str:
    """A program in this interpreter's bin/ (the venv), else on PATH."""
    path = Path(sys.prefix) / "bin" / program
    if path.is_file() and os.access(path, os.X_OK):
        return str(path)
    found = shutil.which(program)
    if not found:
        raise FileNotFoundError(f"{program}: not found in {Path(sys.prefix) / 'bin'} or on PATH")
    return found


def free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def udp_port_bound(port: int, pid: int | None = None) -> bool:
    """Whether some socket is bound to UDP `port` in this process's network namespace (from /proc/net/udp),
    or in process `pid`'s (a child on a simulated host)."""
    hexport = f":{port:04X}"
    net = f"/proc/{pid}/net" if pid is not None else "/proc/net"
    for table in (f"{net}/udp", f"{net}/udp6"):
        with contextlib.suppress(OSError):
            for line in Path(table).read_text().splitlines()[1:]:
                if line.split()[1].endswith(hexport):
                    return True
    return False


def discovery_server_env() -> dict[str, str]:
    """LD_LIBRARY_PATH the wheel's fast-discovery-server binary needs (its RPATH points outside the venv)."""
    site = Path(sys.prefix) / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    dirs = [str(Path(sys.prefix) / "lib"), str(site / "ros_fastrtps.libs")]
    old = os.environ.get("LD_LIBRARY_PATH")
    return {"LD_LIBRARY_PATH": os.pathsep.join(dirs + ([old] if old else []))}


def start_discovery_server(sup: Supervisor, port: int | None = None, host: str = "127.0.0.1",
                           timeout: float = 10.0) -> tuple[Child, str]:
    """Start a Fast DDS discovery server; returns the child and the ROS_DISCOVERY_SERVER value.

    On a simulated host (`sup.place`), `host` is that host's address: the port is one free here (so no
    socket of this namespace can pass for the server's), and the check reads the server's own namespace."""
    placed = bool(sup.place and sup.place("discovery_server"))
    port = port or free_udp_port("127.0.0.1" if placed else host)
    env = {**os.environ, **discovery_server_env()}
    child = sup.start("discovery_server", [venv_bin("fast-discovery-server"), "-i", "0", "-l", host, "-p", str(port)],
                      env=env)
    sup.wait_until(lambda: udp_port_bound(port, child.pid if placed else None), timeout,
                   f"the discovery server on UDP {host}:{port}", watch=[child])
    return child, f"{host}:{port}"
