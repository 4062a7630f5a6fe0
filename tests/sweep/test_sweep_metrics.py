"""alpha_hat tracking metrics (fmus/metrics.py) and the worker's run function."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.metrics import tracking_metrics

T = np.linspace(0.0, 20.0, 20001)


def test_tracking_of_a_step_detected_late():
    alpha = np.where(T < 10.0, 1.0, 0.5)
    est = np.where(T < 10.4, 1.0, 0.5)  # follows the step 0.4 s late
    m = tracking_metrics(T, est, alpha)
    assert m["alpha_hat_detect_time"] == pytest.approx(0.4, abs=1.01e-3)
    # second half [10, 20]: 0.5 of error during 0.4 s
    assert m["alpha_hat_mae"] == pytest.approx(0.5 * 0.4 / 10.0, rel=2e-3)
    assert m["alpha_hat_false_alarm"] == 0.0


def test_false_alarms_are_a_share_of_the_healthy_time():
    alpha = np.ones_like(T)
    est = np.where((T > 2.0) & (T < 7.0), 0.8, 1.0)  # 5 s of 20 below 0.9
    m = tracking_metrics(T, est, alpha)
    assert m["alpha_hat_false_alarm"] == pytest.approx(0.25, abs=1e-3)
    assert m["alpha_hat_detect_time"] is None  # no fault to detect
    assert m["alpha_hat_mae"] == 0.0  # second half exact


def test_constant_fault_never_detected_and_uneven_grid():
    t = np.concatenate([np.linspace(0, 10, 11), np.linspace(10.001, 20, 10000)])
    alpha = np.full_like(t, 0.5)
    m = tracking_metrics(t, np.full_like(t, 0.95), alpha)
    assert m["alpha_hat_detect_time"] is None and m["alpha_hat_false_alarm"] is None
    assert m["alpha_hat_mae"] == pytest.approx(0.45)
    # time-weighted: the sparse first half weighs as much as the dense second half
    est = np.where(t <= 10.0, 0.8, 1.0)  # below 0.9 on [0, 10]
    m = tracking_metrics(t, est, np.ones_like(t))
    assert m["alpha_hat_false_alarm"] == pytest.approx(0.5, abs=1e-3)


def test_a_worker_with_other_metrics_refuses_the_run(fmu_dir):
    from master.sweep import shipping
    from master.sweep.plan import Task
    from master.sweep.worker import run_task

    shipping.register_local("local-test", fmu_dir)
    out = run_task(Task("k", 0, "passive-c0", "paper", 0.01, 1e-3, (), "local-test",
                        metrics="0123456789abcdef"))
    assert "not the client's" in out["status"] and out["metrics"] == {}
    ok = run_task(Task("k", 0, "passive-c0", "paper", 0.01, 1e-3, (), "local-test"))
    assert ok["status"] == "ok" and ok["metrics"]["peak_zs"] == 0.0


@pytest.mark.parametrize("changed", ["fmus/metrics.py", "master/engine/cosim.py",
                                     "master/scenarios/systems.py", "master/sweep/worker.py"])
def test_rows_are_not_reused_after_a_change_of_the_code_behind_them(monkeypatch, changed):
    """The table's metrics_digest (in every run key) covers the metrics and the master's
    engine, scenarios and run function: a row of other code is run again."""
    from pathlib import Path

    from master.sweep import plan

    before = plan.metrics_digest()
    read = Path.read_bytes

    def edited(self: Path) -> bytes:
        data = read(self)
        return data + b"\n# edited\n" if self.as_posix().endswith(changed) else data

    monkeypatch.setattr(Path, "read_bytes", edited)
    assert plan.metrics_digest() != before


def _server(answer: bytes | None):
    """A TCP server on a free port of 127.0.0.1 that accepts and then says ``answer``
    (None: nothing, ever); its address."""
    import socket
    import threading

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(4)

    def serve() -> None:
        held = []
        while True:
            c, _ = s.accept()
            held.append(c)
            if answer is not None:
                c.recv(4096)
                c.sendall(answer)

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{s.getsockname()[1]}"


@pytest.mark.parametrize("answer, words", [
    (None, "no answer within 2 s"),
    (b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nhi", "cannot connect"),
])
def test_a_scheduler_address_that_is_no_dask_scheduler_is_one_line(monkeypatch, answer,
                                                                   words):
    from fmus.errors import MasterError
    from master.sweep import execution

    monkeypatch.setattr(execution, "CONNECT_TIMEOUT", 2.0)  # 30 s in use
    address = _server(answer)
    with pytest.raises(MasterError) as e:  # it waited for ever, or gave a traceback
        execution._connect(address)
    msg = str(e.value)
    assert msg.startswith(f"--scheduler {address}: ") and words in msg and "\n" not in msg
