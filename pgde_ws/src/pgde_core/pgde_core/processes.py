"""Child processes for ROS nodes: a safe environment, start, stop by pid, shared-memory clean-up.

Used by the evolver to start local evaluator/generator nodes and by the tests that bring up
several nodes.  No rclpy here.

Safety rules it enforces (see README, "Isolation"):
- every child runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE`` set (LOCALHOST unless the caller's
  environment already chose a range) and an explicit ``ROS_DOMAIN_ID``;
- children die with their parent (Linux ``PR_SET_PDEATHSIG``), so a killed evolver leaves no
  orphaned evaluators behind;
- only processes started here are ever signalled, by their own pid.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

_PR_SET_PDEATHSIG = 1


def ros_env(domain_id: Optional[int] = None, base: Optional[dict] = None) -> dict:
    """A copy of ``base`` (default os.environ) with loopback-only discovery and a domain id."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env.setdefault('ROS_DOMAIN_ID', '0')
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def _die_with_parent():
    """Run in the child before exec: SIGINT handled normally, SIGTERM when the parent dies.

    A parent started in the background of a shell (``cmd &``) ignores SIGINT, and children
    inherit that; nodes must still stop cleanly on the SIGINT that :meth:`NodeProcess.stop` sends.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


class NodeProcess:
    """One child process (usually a ROS node) with its output in a log file."""

    def __init__(self, argv: Sequence[str], env: Optional[dict] = None, log_path: Optional[Path] = None,
                 name: Optional[str] = None):
        self.argv = list(argv)
        self.env = ros_env(base=env)
        self.name = name or Path(self.argv[0]).name
        self.log_path = Path(log_path) if log_path else None
        self.proc: Optional[subprocess.Popen] = None
        self._log = None

    def start(self) -> 'NodeProcess':
        out = subprocess.DEVNULL
        if self.log_path:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self._log = open(self.log_path, 'ab')
            out = self._log
        self.proc = subprocess.Popen(self.argv, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        return self

    @property
    def pid(self) -> Optional[int]:
        return self.proc.pid if self.proc else None

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            os.kill(self.proc.pid, sig)

    def stop(self, timeout: float = 10.0) -> Optional[int]:
        """SIGINT (a clean rclpy shutdown), then SIGTERM, then SIGKILL; returns the exit code."""
        if self.proc is None:
            return None
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            if sig != signal.SIGKILL:
                os.kill(self.proc.pid, signal.SIGCONT)  # a paused (SIGSTOP) child must run to exit
            os.kill(self.proc.pid, sig)
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        if self._log:
            self._log.close()
            self._log = None
        return self.proc.poll()

    def output(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path and self.log_path.exists() else ''


def node_argv(package: str, executable: str, node_name: str, params: Optional[dict] = None,
              namespace: Optional[str] = None) -> list:
    """The command line of an installed ROS executable, resolved as ``ros2 run`` does
    (``<prefix>/lib/<package>/<executable>`` from the ament index), renamed and parametrised."""
    from ament_index_python.packages import get_package_prefix
    argv = [str(Path(get_package_prefix(package)) / 'lib' / package / executable), '--ros-args',
            '-r', f'__node:={node_name}']
    if namespace:
        argv += ['-r', f'__ns:={namespace}']
    for key, value in (params or {}).items():
        argv += ['-p', f'{key}:={value}']
    return argv


def fastdds_tool() -> Optional[str]:
    here = Path(sys.executable).parent / 'fastdds'
    return str(here) if here.exists() else shutil.which('fastdds')


SHM_DIR = Path('/dev/shm')


def _files_held_by_live_processes() -> set:
    """Paths under /dev/shm that some live process has open or mapped."""
    held = set()
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for fd in (proc / 'fd').iterdir():
                try:
                    held.add(os.readlink(fd))
                except OSError:
                    pass
            held.update(line.split(None, 5)[-1] for line in (proc / 'maps').read_text().splitlines()
                        if str(SHM_DIR) + '/' in line)
        except OSError:
            continue
    return held


def stale_shm_files() -> set:
    """Fast DDS files of this user in /dev/shm that no live process holds (left by killed nodes)."""
    uid = os.getuid()
    files = set()
    for path in list(SHM_DIR.glob('fastrtps_*')) + list(SHM_DIR.glob('sem.fastrtps_*')):
        try:
            if path.stat().st_uid == uid:
                files.add(str(path))
        except OSError:
            pass
    held = _files_held_by_live_processes()
    # A port's mutex (sem.fastrtps_portN_mutex) is stale when its port segment is.
    return {f for f in files - held
            if not Path(f).name.startswith('sem.') or str(SHM_DIR / Path(f).name[4:-6]) not in held}


def clean_shm(timeout: float = 20.0) -> None:
    """Remove Fast DDS shared-memory files that no live process holds (left by killed nodes).

    ``fastdds shm clean`` removes zombie segments; port segments of a killed process (and their
    semaphores) it leaves, so those are removed here, only this user's and only when no live
    process has them open or mapped.
    """
    tool = fastdds_tool()
    if tool:
        subprocess.run([tool, 'shm', 'clean'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=timeout, check=False)
    for path in stale_shm_files():
        try:
            os.unlink(path)
        except OSError:
            pass


def wait_for(predicate, timeout: float, interval: float = 0.1) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass (bounded waiting for tests)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
