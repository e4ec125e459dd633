"""Key presses from a terminal: stdin in cbreak mode, bytes decoded to key names (ROS-free).

cbreak, not full raw mode: keys arrive one at a time without echo, while output
processing stays on (a printed newline still returns the carriage) and Ctrl-C
still raises SIGINT, which the node turns into its clean stop (zero command first).

Names: printable characters as themselves, 'space', 'up' 'down' 'left' 'right'
(the ESC [ A..D and ESC O A..D sequences terminals send), 'ctrl-c', 'ctrl-d', 'esc'.
"""

from __future__ import annotations

import os
import select
import termios
import tty

ARROWS = {b"A": "up", b"B": "down", b"C": "right", b"D": "left"}
CONTROL = {0x03: "ctrl-c", 0x04: "ctrl-d", 0x1B: "esc"}


class NotATerminal(RuntimeError):
    """stdin is no terminal (redirected, or started by a supervisor); str() says what to do."""


class KeyDecoder:
    """Bytes in, key names out; an escape sequence split across reads is completed by the next one."""

    def __init__(self) -> None:
        self._pending = b""

    def feed(self, data: bytes) -> list[str]:
        data = self._pending + data
        self._pending = b""
        keys: list[str] = []
        i = 0
        while i < len(data):
            byte = data[i]
            if byte == 0x1B:
                if i + 1 >= len(data) or (data[i + 1 : i + 2] in (b"[", b"O") and i + 2 >= len(data)):
                    self._pending = data[i:]  # maybe the start of a sequence: wait for the rest
                    break
                if data[i + 1 : i + 2] in (b"[", b"O"):
                    end = i + 2
                    # CSI: parameter bytes 0x30-0x3F, then one final byte 0x40-0x7E.
                    while end < len(data) and 0x30 <= data[end] <= 0x3F:
                        end += 1
                    if end >= len(data):
                        self._pending = data[i:]
                        break
                    final = data[end : end + 1]
                    if end == i + 2 and final in ARROWS:
                        keys.append(ARROWS[final])
                    i = end + 1  # other sequences (F keys, Home, ...) are skipped
                    continue
                keys.append("esc")
                i += 1
                continue
            if byte == 0x20:
                keys.append("space")
            elif byte in CONTROL:
                keys.append(CONTROL[byte])
            elif 0x20 < byte < 0x7F:
                keys.append(chr(byte))
            i += 1
        return keys

    def flush(self) -> list[str]:
        """A lone ESC with nothing after it within a read timeout was the Escape key."""
        pending, self._pending = self._pending, b""
        return ["esc"] if pending else []


class CbreakTerminal:
    """The terminal on fd in cbreak mode until restore(); read_keys() waits up to a timeout."""

    def __init__(self, fd: int) -> None:
        if not os.isatty(fd):
            raise NotATerminal(
                "stdin is not a terminal: run the teleop in a terminal of its own (make teleop), "
                "not with its input redirected"
            )
        self.fd = fd
        self._saved = termios.tcgetattr(fd)
        self._decoder = KeyDecoder()
        self.closed = False  # the terminal went away (end of input)
        tty.setcbreak(fd, termios.TCSANOW)

    def read_keys(self, timeout_s: float) -> list[str]:
        """Keys typed within timeout_s ([] if none); sets `closed` at end of input."""
        ready, _, _ = select.select([self.fd], [], [], timeout_s)
        if not ready:
            return self._decoder.flush()
        try:
            data = os.read(self.fd, 256)
        except OSError:  # the pseudo-terminal's other side closed (EIO)
            data = b""
        if not data:
            self.closed = True
            return self._decoder.flush()
        return self._decoder.feed(data)

    def restore(self) -> None:
        """Back to the mode the terminal had (safe to call twice, and on a terminal that is gone)."""
        if self._saved is not None:
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            except termios.error:
                pass
            self._saved = None
