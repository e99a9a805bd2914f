"""fop.daemon against a real fopd: register, warm solves that agree with fop.solve, shape
checks before anything is sent, a rejected request naming contact and field, unregister on
close (counted by the daemon's exit summary)."""

import json
import math
import os
import signal
import subprocess
import tempfile

import numpy as np
import pytest

import fop
from conftest import need

try:
    import fop.daemon as daemon
except ImportError:  # iceoryx2 missing
    daemon = None

HAND = [
    fop.Contact([0.04, 0.01, 0.0], [-1, 0, 0], 0.5),
    fop.Contact([-0.04, 0.01, 0.0], [1, 0, 0], 0.5),
    fop.Contact([0.0, -0.04, 0.0], [0, 1, 0], 0.5, tangent=[1, 0, 0], max_normal=50.0),
]
GRAVITY = [0, 0, -4.905, 0, 0, 0]


@pytest.fixture
def fopd(fopd_bin):
    need(daemon is not None, "iceoryx2 (pip install 'fop[daemon]')")
    daemon.iox2.set_log_level(daemon.iox2.LogLevel.Error)
    with tempfile.TemporaryDirectory() as logs:
        service = f"fop-pytest/{os.getpid()}-{id(logs)}"
        proc = subprocess.Popen(
            [str(fopd_bin), "run", "--service", service, "--mode", "event", "--log-dir", logs],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            yield service, proc
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def stop(proc):
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_round_trip(fopd):
    service, proc = fopd
    problem = fop.Problem(HAND, GRAVITY)
    n = 20
    with daemon.FopdClient(service) as client:
        first = client.register(HAND, GRAVITY)
        assert first.status == "optimal" and client.session != 0
        for k in range(n):
            w = [0.2 * math.sin(0.1 * k), 0.1, -4.905, 0, 0, 0.001 * k]
            r = client.solve(w, pose=[0, 0, 0.2, 0, 0, 0, 1] if k % 2 else None)
            local = fop.solve(problem.with_wrench(w))
            assert r.status == local.status == "optimal"
            assert r.lower_bound <= local.value * (1 + 1e-9) and local.lower_bound <= r.value * (1 + 1e-9)
            assert r.forces_global.shape == (3, 6) and r.dual.shape == (6,)
            res = np.array(w, dtype=float)
            for c, f in zip(HAND, r.forces_global):
                res[:3] += f[:3]
                res[3:] += np.cross(c.position, f[:3]) + f[3:]
            assert np.abs(res).max() < 1e-6
            assert math.isclose(np.linalg.norm(r.forces_global[:, :3], axis=1).max(), r.value, rel_tol=1e-6)
        assert r.warm_started
        # Wrong shapes never reach the daemon.
        for bad in ([0, 0, -1], [0.0] * 8, np.zeros((2, 3))):
            with pytest.raises(ValueError, match="wrench: expected shape"):
                client.solve(bad)
        with pytest.raises(ValueError, match="pose: expected shape"):
            client.solve(GRAVITY, pose=[0, 0, 0])
        with pytest.raises(ValueError, match=r"contacts: expected 1 to 32 contacts, got 33"):
            daemon.FopdClient.register(client, HAND * 11, GRAVITY)
        assert client.session != 0  # the rejected register changed nothing
        # A value the daemon rejects: the contact and the field are named.
        with daemon.FopdClient(service) as other:
            garbage = [{"position": c.position, "normal": c.normal, "mu": c.mu} for c in HAND]
            garbage[1]["mu"] = math.nan
            with pytest.raises(daemon.FopdError) as e:
                other.register(garbage, GRAVITY)
            assert (e.value.code, e.value.contact, e.value.field) == ("invalid", 1, "mu")
            assert "contacts[1].mu" in str(e.value)
            with pytest.raises(ValueError, match=r"contacts\[0\].position: expected shape \(3,\)"):
                other.register([{"position": [0, 0], "normal": [0, 0, 1], "mu": 0.5}], GRAVITY)
    assert client.session == 0
    with pytest.raises(daemon.FopdError, match="no registered grasp"):
        client.solve(GRAVITY)
    summary = stop(proc)
    # register + n solves + the rejected register + the unregister on close
    assert summary["requests"] == n + 3, summary
    assert summary["solves"] == n and summary["errors"] == 1


def test_register_arguments_are_checked_not_converted(fopd):
    """Issue 19 failure 8: max_newton_steps 2**32 + 5 became 5, 1.9 became 1, "7" was
    accepted, and warm_start="no" meant True. Each is now a ValueError naming the argument,
    raised before anything is sent; the daemon's status names are those of fop.solve."""
    service, proc = fopd
    with daemon.FopdClient(service) as client:
        for steps in (2**32 + 5, -1, 1.9, "7", True, None):
            with pytest.raises(ValueError, match="max_newton_steps: expected an integer"):
                client.register(HAND, GRAVITY, max_newton_steps=steps)
        for warm in ("no", 1, 0, None):
            with pytest.raises(ValueError, match="warm_start: expected True or False"):
                client.register(HAND, GRAVITY, warm_start=warm)
        for tol in ("0.001", None):
            with pytest.raises(ValueError, match="rel_tol: expected a real number"):
                client.register(HAND, GRAVITY, rel_tol=tol)
        r = client.register(HAND, GRAVITY, max_newton_steps=np.uint32(150), warm_start=np.bool_(False))
        local = fop.solve(fop.Problem(HAND, GRAVITY))
        assert (r.status, r.outcome) == (local.status, local.outcome) == ("optimal", "optimal")
        # A tolerance the library rejects comes back from the daemon naming the setting.
        with pytest.raises(daemon.FopdError) as e:
            client.register(HAND, GRAVITY, abs_tol=1e300)
        assert (e.value.code, e.value.field) == ("invalid", "settings")
        assert "abs_tol" in str(e.value)
    summary = stop(proc)
    # Only the valid register, the one the daemon rejected and the unregister reached it.
    assert summary["requests"] == 3, summary


def test_a_daemon_with_its_own_ipc_root(fopd_bin):
    """A daemon given --ipc-root serves a client given the same ipc_root."""
    need(daemon is not None, "iceoryx2 (pip install 'fop[daemon]')")
    with tempfile.TemporaryDirectory() as work:
        root = os.path.join(work, "ipc")
        service = f"fop-pytest/root-{os.getpid()}"
        proc = subprocess.Popen(
            [str(fopd_bin), "run", "--service", service, "--mode", "event", "--no-log",
             "--ipc-root", root],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            with daemon.FopdClient(service, ipc_root=root) as client:
                assert client.register(HAND, GRAVITY).status == "optimal"
            assert os.path.isdir(os.path.join(root, "services"))
            assert stop(proc)["requests"] == 2
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
