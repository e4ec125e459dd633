"""The teleop executable in a pseudo-terminal, typed at as a person would (ROS-free).

Used by `make drive-check` and the teleop tests. The child gets the pty as its
controlling terminal (so the pty's Ctrl-C is a SIGINT, as in a real terminal) and
a session of its own; a reader thread drains its output all the time, so the
teleop never blocks writing its status line.
"""

from __future__ import annotations

import fcntl
import os
import signal
import struct
import subprocess
import termios
import threading
import time
from collections.abc import Mapping, Sequence

# A desktop's default autorepeat (GNOME: 500 ms delay, then 30 per second).
AUTOREPEAT_DELAY_S = 0.5
AUTOREPEAT_PERIOD_S = 1.0 / 30.0
ARROW_UP = b"\x1b[A"


def _controlling_terminal() -> None:
    """In the child, after setsid: the pty on stdin becomes the controlling terminal."""
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class PtyTeleop:
    def __init__(self, command: Sequence[str], env: Mapping[str, str], columns: int = 160) -> None:
        self._master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, columns, 0, 0))
        try:
            self.proc = subprocess.Popen(
                list(command),
                stdin=slave,
                stdout=slave,
                stderr=slave,
                env=dict(env),
                start_new_session=True,
                preexec_fn=_controlling_terminal,
            )
        finally:
            os.close(slave)
        self._output = bytearray()
        self._output_lock = threading.Lock()
        self._reader = threading.Thread(target=self._drain, name="pty-reader", daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        while True:
            try:
                data = os.read(self._master, 4096)
            except OSError:  # EIO: the child closed its side
                return
            if not data:
                return
            with self._output_lock:
                self._output += data

    # --- typing ----------------------------------------------------------------------------------
    def type(self, keys: bytes | str) -> None:
        os.write(self._master, keys.encode() if isinstance(keys, str) else keys)

    def hold(self, key: bytes | str, seconds: float) -> tuple[float, float]:
        """Hold a key as a terminal's autorepeat sends it; (first, last) send times (monotonic s)."""
        first = time.monotonic()
        self.type(key)
        time.sleep(min(AUTOREPEAT_DELAY_S, seconds))
        last = first
        next_s = first + AUTOREPEAT_DELAY_S
        while next_s <= first + seconds:
            time.sleep(max(0.0, next_s - time.monotonic()))
            self.type(key)
            last = time.monotonic()
            next_s += AUTOREPEAT_PERIOD_S
        return first, last

    # --- reading ---------------------------------------------------------------------------------
    def output(self) -> str:
        with self._output_lock:
            return self._output.decode(errors="replace")

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.proc.poll() is not None:
                time.sleep(0.2)  # what it printed last may still be in the pty
                return text in self.output()
            time.sleep(0.05)
        return text in self.output()

    # --- ending ----------------------------------------------------------------------------------
    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def freeze(self) -> None:
        """SIGSTOP: the teleop hangs as it is, sending nothing (a stuck process, a lost link)."""
        os.killpg(self.proc.pid, signal.SIGSTOP)

    def thaw(self) -> None:
        os.killpg(self.proc.pid, signal.SIGCONT)

    def kill(self) -> None:
        """SIGKILL the whole session (no zero command: the publisher just goes quiet)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()

    def close(self) -> None:
        self.kill()
        self._reader.join(timeout=1.0)
        try:
            os.close(self._master)
        except OSError:
            pass

    def __enter__(self) -> PtyTeleop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
