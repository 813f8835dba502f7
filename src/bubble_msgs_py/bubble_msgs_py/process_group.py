"""Start and stop node executables as separate processes (there is no `launch` off the cell).

Each process runs `python -m <module>` with this interpreter and the caller's environment
(the ROS wheels' bootstrapper has set the library paths in it) and `NODE_ENVIRONMENT`
where the caller's does not set it, in its own session so that a signal reaches it alone.
Output lines are collected, and echoed with a prefix if asked.
"""

import os
import re
import signal
import subprocess
import sys
import threading
import time

# The nodes of the suite share the cell computer's cores: OpenMP threads (torch's) that
# wait for work sleep rather than spin, as libgomp's default has them do, since a spinning
# thread of one node takes the core a working thread of another needs (in the closed loop
# on two cores, the controller's step took half again as long; benchmarks/loop_step.py).
# OpenMP reads it once, as the node starts, so it goes into the environment it starts in;
# the launch files give it too (`bubble_bringup.cell_nodes`).
NODE_ENVIRONMENT = {'OMP_WAIT_POLICY': 'PASSIVE'}


def node_environment(environment=None):
    """Return `NODE_ENVIRONMENT` less what `environment` (default os.environ) sets itself."""
    environment = os.environ if environment is None else environment
    return {k: v for k, v in NODE_ENVIRONMENT.items() if k not in environment}


def module_command(module, *args):
    """Return the argv that runs `python -m module args...` with this interpreter."""
    return [sys.executable, '-m', module, *map(str, args)]


def ros_args(parameters):
    """Return ['--ros-args', '-p', 'name:=value', ...] for a dict of ROS parameters."""
    args = ['--ros-args']
    for name, value in parameters.items():
        args += ['-p', f'{name}:={parameter_value(value)}']
    return args


def parameter_value(value):
    """Return `value` as the YAML of a `-p name:=value`.

    Strings are quoted so that one reading like a number or a boolean ('1.0', 'on') stays
    a string, and '' is an empty string rather than nothing.
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(parameter_value(item) for item in value) + ']'
    return str(value)


class NodeProcess:
    """One child process with its collected output.

    Args:
        name: a short label for messages and the echo prefix.
        argv: the command line.
        env: extra environment variables on top of this process's environment.
        echo: print each output line as `[name] line`.
    """

    def __init__(self, name, argv, env=None, echo=False):
        self.name = name
        self.lines = []
        self._echo = echo
        self._lock = threading.Condition()
        self.process = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            text=True, bufsize=1, env={**node_environment(), **os.environ,
                                       'PYTHONUNBUFFERED': '1', **(env or {})},
            start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            line = line.rstrip('\n')
            with self._lock:
                self.lines.append(line)
                self._lock.notify_all()
            if self._echo:
                print(f'[{self.name}] {line}', flush=True)

    @property
    def output(self):
        """Everything the process printed so far, as one string."""
        with self._lock:
            return '\n'.join(self.lines)

    def wait_for_line(self, pattern, timeout):
        """Return the first output line matching the regex `pattern`, or None on timeout."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                for line in self.lines:
                    if regex.search(line):
                        return line
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (self.process.poll() is not None and
                                      not self._reader.is_alive()):
                    return None
                self._lock.wait(min(remaining, 0.1))

    def send_signal(self, signum):
        """Send a signal to the process, if it still runs."""
        if self.process.poll() is None:
            self.process.send_signal(signum)

    def stop(self, timeout=10.0, signum=signal.SIGINT):
        """Stop the process: `signum`, then SIGTERM, then SIGKILL; return its exit status."""
        status = None
        for sig in (signum, signal.SIGTERM, signal.SIGKILL):
            self.send_signal(sig)
            try:
                status = self.process.wait(timeout)
                break
            except subprocess.TimeoutExpired:
                continue
        self._reader.join(timeout)
        return status

    def wait(self, timeout):
        """Wait for the process to exit by itself; return its status (None on timeout)."""
        try:
            status = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        self._reader.join(timeout)
        return status


class ProcessGroup:
    """Processes started together and stopped together (in reverse order) on exit."""

    def __init__(self, env=None, echo=False):
        self._env, self._echo = env, echo
        self.processes = []

    def start(self, name, argv):
        """Start one more process; return its `NodeProcess`."""
        process = NodeProcess(name, argv, self._env, self._echo)
        self.processes.append(process)
        return process

    def stop(self):
        """Stop every process that still runs."""
        for process in reversed(self.processes):
            process.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
