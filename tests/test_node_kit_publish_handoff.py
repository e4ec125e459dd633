"""The node kit's publish hand-off: a control loop's offer never waits for a blocked publish."""

import threading

from solo12_node_kit.publish_handoff import PublishHandoff


def test_offer_returns_while_a_publish_is_blocked_and_only_the_newest_waits():
    release = threading.Event()
    first_publish_started = threading.Event()
    published: list[int] = []

    def publish(sample: int) -> None:
        if not published:
            first_publish_started.set()
            assert release.wait(timeout=10.0)  # a DDS write blocked by discovery
        published.append(sample)

    handoff = PublishHandoff(publish, name="test_publisher")
    handoff.start()
    handoff.offer(1)
    assert first_publish_started.wait(timeout=10.0)
    # The loop goes on offering while the write hangs: each offer returns at once, and
    # every one but the newest is replaced before it could go out.
    done_offering = threading.Event()

    def loop() -> None:
        for sample in range(2, 12):
            handoff.offer(sample)
        done_offering.set()

    threading.Thread(target=loop).start()
    assert done_offering.wait(timeout=10.0)  # not behind the blocked publish
    assert published == []
    release.set()
    handoff.stop(timeout_s=10.0)  # publishes what waits, then ends
    assert published == [1, 11]
    assert handoff.offered == 11 and handoff.published == 2 and handoff.replaced == 9
    assert handoff.take_publish_max_s() > 0.0 and handoff.take_publish_max_s() == 0.0


def test_a_failing_publish_is_reported_once_and_ends_the_thread():
    errors: list[BaseException] = []
    reported = threading.Event()

    def publish(sample: int) -> None:
        raise RuntimeError("publisher gone")

    def on_error(error: BaseException) -> None:
        errors.append(error)
        reported.set()

    handoff = PublishHandoff(publish, on_error=on_error)
    handoff.start()
    handoff.offer(1)
    assert reported.wait(timeout=10.0)
    handoff._thread.join(timeout=10.0)
    assert not handoff._thread.is_alive()
    assert [str(e) for e in errors] == ["publisher gone"] and str(handoff.error) == "publisher gone"
    handoff.offer(2)  # still never blocks; nothing publishes any more
    handoff.stop()
