"""SIGINT/SIGTERM stop nodes and supervisors whatever dispositions they inherited (issue 14, item 9).

A stack started from a script with `&`, or with nohup, inherits SIGINT *ignored*. The unit
tests pin StopSignals (solo12_node_kit.stop_signals); the stack test starts bringup the
way such a script does and stops it with SIGINT, then SIGTERM, while its nodes still start.
"""

import os
import re
import signal
import subprocess
import sys
import time

import pytest
from solo12_node_kit.stop_signals import StopSignals, reset_in_child


def _ignore_sigint() -> None:
    """In a child before exec: SIGINT ignored, as `cmd &` in a script or nohup leave it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_a_signal_sets_the_flag_and_check_raises_between_spins():
    stop = StopSignals()
    previous = signal.getsignal(signal.SIGINT)
    assert stop.install()
    try:
        os.kill(os.getpid(), signal.SIGTERM)  # the handler only sets the flag: no exception here
        time.sleep(0.01)
        assert stop.is_set() and stop.signal_name == "SIGTERM"
        # A second signal would now end the process (a clean stop that hangs).
        assert signal.getsignal(signal.SIGINT) is signal.SIG_DFL
        with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
            stop.check()
    finally:
        stop.uninstall()
    assert signal.getsignal(signal.SIGINT) is previous


def test_while_interrupting_the_signal_raises_at_once():
    stop = StopSignals(interrupting=True)
    stop.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # interrupted long before this ends
        assert stop.is_set()
    finally:
        stop.uninstall()


def test_install_outside_the_main_thread_does_nothing():
    import threading

    results = []
    thread = threading.Thread(target=lambda: results.append(StopSignals().install()))
    thread.start()
    thread.join()
    assert results == [False]


def test_a_child_gets_the_default_dispositions_back():
    show = (
        "import signal; print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN, "
        "signal.getsignal(signal.SIGINT) is signal.default_int_handler, "
        "signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)"
    )

    def ignore_then_reset() -> None:
        _ignore_sigint()
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        reset_in_child()

    def run(preexec) -> list[str]:
        return subprocess.run(
            [sys.executable, "-c", show], capture_output=True, text=True, preexec_fn=preexec
        ).stdout.split()

    assert run(_ignore_sigint) == ["True", "False", "True"]  # inherited: Ctrl-C does nothing
    assert run(ignore_then_reset) == ["False", "True", "True"]  # Python's KeyboardInterrupt again


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda sig: sig.name)
def test_bringup_started_with_sigint_ignored_stops_on_a_signal_while_its_nodes_start(
    domain_id, tmp_path, sig
):
    from ros_harness import executable_path, ros_env

    log_path = tmp_path / "bringup.log"
    cmd = [
        str(executable_path("solo12_sim", "bringup")),
        *("--headless", "--commands", "external", "--out", str(tmp_path / "run")),
    ]
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            cmd,
            env=ros_env(domain_id),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_ignore_sigint,
        )
    try:
        deadline = time.monotonic() + 60.0
        while "starting sim_node" not in log_path.read_text() and time.monotonic() < deadline:
            assert proc.poll() is None, log_path.read_text()
            time.sleep(0.1)
        time.sleep(2.0)  # the nodes are importing or being built now, bringup waits for them
        proc.send_signal(sig)
        rc = proc.wait(timeout=30.0)
        output = log_path.read_text()
        assert rc == 0, output
        assert f"interrupted ({sig.name})" in output, output
        ended = re.search(r"nodes ended: (.*)", output)
        assert ended, output
        codes = dict(re.findall(r"(\w+) rc=(-?\d+)", ended.group(1)))
        assert len(codes) == 5, ended.group(0)
        # 0, or -2 for a node the SIGINT caught while it imported; -9 would mean it ignored the SIGINT.
        assert all(code in ("0", "-2") for code in codes.values()), ended.group(0)
        assert output.strip().splitlines()[-1].startswith("distance_m="), output
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
