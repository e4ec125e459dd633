"""Publish from a thread of its own, so a control loop never blocks on DDS.

Why: Fast DDS's DataWriter::write can block while the participant matches a
new reader, even for a best-effort writer (eProsima/Fast-DDS#3566,
ros2/rmw_fastrtps#754). Measured here with `make stress`: sim_node's
joint_states publish call took up to 333 ms while read-only onlookers joined
the walking stack. A control loop that publishes itself stops for as long.

`PublishHandoff` is the bounded hand-off between the two: the loop `offer`s
its newest sample (a lock held for one assignment, never for a publish) and a
publisher thread publishes it. Only the newest waiting sample counts: one
offered while the previous is still waiting replaces it (`replaced`), as the
depth-1 sensor topics would drop it anyway. So a blocked write delays the
stream and costs the samples in between, never the loop's period.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

from solo12_node_kit.realtime import set_thread_fifo

T = TypeVar("T")


class PublishHandoff(Generic[T]):
    """`offer(sample)` from the loop; `publish(sample)` runs in this object's thread."""

    def __init__(
        self,
        publish: Callable[[T], None],
        name: str = "publisher",
        realtime_priority: int = 0,
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        self._publish = publish
        self._on_error = on_error
        self._condition = threading.Condition()
        self._pending: T | None = None
        self._has_pending = False
        self._stopping = False
        self.realtime_priority = int(realtime_priority)
        self.realtime_error = "off"
        self.offered = 0
        self.published = 0
        self.replaced = 0  # offered samples that a newer one replaced before they were published
        self.publish_max_s = 0.0  # longest publish call since the last take_publish_max_s()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._started = threading.Event()

    def start(self) -> None:
        self._thread.start()
        self._started.wait(timeout=1.0)

    def offer(self, sample: T) -> None:
        """Hand `sample` over for publishing; never waits for a publish."""
        with self._condition:
            if self._has_pending:
                self.replaced += 1
            self._pending, self._has_pending = sample, True
            self.offered += 1
            self._condition.notify()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Publish what is waiting, then end the thread (bounded by timeout_s if a write hangs)."""
        with self._condition:
            self._stopping = True
            self._condition.notify()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=timeout_s)

    def take_publish_max_s(self) -> float:
        with self._condition:
            longest, self.publish_max_s = self.publish_max_s, 0.0
        return longest

    def _run(self) -> None:
        if self.realtime_priority > 0:
            self.realtime_error = set_thread_fifo(self.realtime_priority)
        self._started.set()
        while True:
            with self._condition:
                while not self._has_pending and not self._stopping:
                    self._condition.wait()
                if not self._has_pending:  # stopping, nothing left
                    return
                sample, self._pending, self._has_pending = self._pending, None, False
            start_s = time.monotonic()
            try:
                self._publish(sample)
            except BaseException as error:  # the owner decides; the thread ends
                self.error = error
                if self._on_error is not None:
                    self._on_error(error)
                return
            took_s = time.monotonic() - start_s
            with self._condition:
                self.published += 1
                self.publish_max_s = max(self.publish_max_s, took_s)
