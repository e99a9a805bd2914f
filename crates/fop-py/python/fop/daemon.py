"""Client of the fopd daemon over iceoryx2 (``pip install fop[daemon]``: ``iceoryx2==0.10.0``).

The daemon (``crates/fopd``) keeps one solver per registered grasp and answers solve
requests over shared memory, warm-starting each from the last. The ctypes structures below
mirror the byte layout documented in ``crates/fopd/src/msg.rs``; sizes and offsets are
asserted at import time, and every argument is checked before it is written (a wrong shape
raises ``ValueError``, never pads or truncates)::

    import fop
    from fop.daemon import FopdClient

    contacts = [fop.Contact([0.04, 0.01, 0], [-1, 0, 0], 0.5), ...]
    with FopdClient("fopd") as client:           # unregisters on exit
        client.register(contacts, [0, 0, -4.905, 0, 0, 0])
        r = client.solve([0.1, 0, -4.905, 0, 0, 0])
        r.status, r.value, r.forces_global       # "optimal", F_max, (M, 6) ndarray

``python -m fop.daemon --service NAME --check`` registers a grasp, solves a few wrenches,
verifies the answers physically (force balance, friction cones, certified bound) and that a
garbage request is rejected with a message naming the field; it exits non-zero on failure.
"""

import argparse
import ctypes
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

import iceoryx2 as iox2

from . import OBJECTIVES, STATUS_NAMES, Contact

__all__ = ["MAX_CONTACTS", "METHODS", "DaemonResult", "FopdClient", "FopdError"]

MAX_CONTACTS = 32
MESSAGE_LEN = 92

KIND_REGISTER, KIND_SOLVE, KIND_UNREGISTER = 1, 2, 3
# The register's `method` names (those of fop.solve) and their wire codes
# (fop_log::wire::method_code).
METHODS = {"auto": 0, "primal-dual": 1, "primal_dual": 1, "barrier": 2}
FLAG_NOTIFY, FLAG_POSE = 1, 2
CONTACT_HAS_TANGENT, CONTACT_HAS_MAX_NORMAL, CONTACT_HAS_MIN_NORMAL = 1, 2, 4
CODES = {0: "ok", 1: "invalid", 2: "unknown_session", 3: "too_many_contacts",
         4: "server_full", 5: "bad_kind", 6: "unavailable"}
# error_field codes 1-10 are fop::Field in wire order (crates/fopd/src/msg.rs, FIELDS).
FIELDS = {1: "contacts", 2: "position", 3: "normal", 4: "tangent", 5: "mu", 6: "torsion",
          7: "max_normal", 8: "min_normal", 9: "wrench", 10: "settings", 11: "model",
          12: "flags", 13: "pose", 14: "object_size"}

Vec3 = ctypes.c_double * 3
Vec6 = ctypes.c_double * 6
Vec7 = ctypes.c_double * 7


class ContactMsg(ctypes.Structure):
    """One contact (112 bytes)."""

    _fields_ = [
        ("position", Vec3),
        ("normal", Vec3),
        ("tangent", Vec3),
        ("mu", ctypes.c_double),
        ("torsion", ctypes.c_double),
        ("max_normal", ctypes.c_double),
        ("min_normal", ctypes.c_double),
        ("model", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "fopd::ContactMsg"


class ContactVec(ctypes.Structure):
    """iceoryx2 ``StaticVec<ContactMsg, 32>``: the element array, then a u64 length."""

    _fields_ = [("data", ContactMsg * MAX_CONTACTS), ("len", ctypes.c_uint64)]


class ForceVec(ctypes.Structure):
    """iceoryx2 ``StaticVec<[f64; 6], 32>``."""

    _fields_ = [("data", Vec6 * MAX_CONTACTS), ("len", ctypes.c_uint64)]


class Request(ctypes.Structure):
    """``fopd::Request`` (3800 bytes)."""

    _fields_ = [
        ("kind", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("session", ctypes.c_uint64),
        ("warm_start_max_steps", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("wrench", Vec6),
        ("objective", ctypes.c_uint32),
        ("max_newton_steps", ctypes.c_uint32),
        ("rel_tol", ctypes.c_double),
        ("abs_tol", ctypes.c_double),
        ("upper_target", ctypes.c_double),
        ("lower_target", ctypes.c_double),
        ("warm_start", ctypes.c_uint32),
        ("method", ctypes.c_uint32),
        ("pose", Vec7),
        ("object_size", Vec3),
        ("contacts", ContactVec),
    ]

    @staticmethod
    def type_name() -> str:
        return "fopd::Request"


class Response(ctypes.Structure):
    """``fopd::Response`` (1768 bytes)."""

    _fields_ = [
        ("kind", ctypes.c_uint32),
        ("code", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("session", ctypes.c_uint64),
        ("status", ctypes.c_uint32),
        ("server_mode", ctypes.c_uint32),
        ("value", ctypes.c_double),
        ("lower_bound", ctypes.c_double),
        ("f_max", ctypes.c_double),
        ("dual", Vec6),
        ("newton_steps", ctypes.c_uint32),
        ("phase1_steps", ctypes.c_uint32),
        ("warm_started", ctypes.c_uint32),
        ("error_contact", ctypes.c_int32),
        ("solve_ns", ctypes.c_uint64),
        ("error_field", ctypes.c_uint32),
        ("message", ctypes.c_char * MESSAGE_LEN),
        ("forces", ForceVec),
    ]

    @staticmethod
    def type_name() -> str:
        return "fopd::Response"


# The layout contract with the Rust side (crates/fopd/src/msg.rs).
assert ctypes.sizeof(ContactMsg) == 112
assert ctypes.sizeof(Request) == 3800 and ctypes.alignment(Request) == 8
assert Request.pose.offset == 128 and Request.object_size.offset == 184
assert Request.contacts.offset == 208
assert ctypes.sizeof(Response) == 1768 and ctypes.alignment(Response) == 8
assert Response.message.offset == 132 and Response.forces.offset == 224


class FopdError(RuntimeError):
    """The daemon rejected a request, or did not answer. ``code`` is the daemon's code name
    ("invalid", "unknown_session", ...) or None for a timeout; ``contact`` and ``field`` name
    the rejected input when the daemon said which."""

    def __init__(self, message, code=None, contact=None, field=None):
        super().__init__(message)
        self.code = code
        self.contact = contact
        self.field = field


@dataclass(frozen=True)
class DaemonResult:
    """One answer of the daemon. ``status`` is the solver's status name, as
    ``Solution.status`` and ``fop solve``'s ``status``; ``outcome`` its class ("optimal",
    "infeasible" strictly or practically, or "error"), as ``Solution.outcome``.
    ``forces_global`` (M, 6): per contact the global force, then the moment τ·n̂ (as
    ``Solution.forces_global``); ``dual`` (6,)."""

    status: str
    outcome: str
    value: float
    lower_bound: float
    f_max: float
    dual: np.ndarray
    forces_global: np.ndarray
    newton_steps: int
    phase1_steps: int
    warm_started: bool
    solve_ns: int
    session: int
    server_mode: str


def _real(x, shape, name):
    """``x`` as a float64 array of exactly ``shape``, or ValueError."""
    a = np.asarray(x)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers of shape {shape}, got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got shape {a.shape}")
    return a.astype(np.float64)


def _number(x, name):
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a real number, got {type(x).__name__}")
    return float(x)


def _count(x, name, hi):
    """``x`` as an integer in 0..=hi, or ValueError (no truncation, no wrap-around: 1.9,
    "7", True and 2**32 + 5 are all refused)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer in 0..={hi}, got {type(x).__name__} {x!r}")
    if not 0 <= int(x) <= hi:
        raise ValueError(f"{name}: expected an integer in 0..={hi}, got {x}")
    return int(x)


def _flag(x, name):
    """``x`` as a bool, or ValueError ("no", 0 and None are not booleans)."""
    if not isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{name}: expected True or False, got {type(x).__name__} {x!r}")
    return bool(x)


def _outcome(status):
    """The class of a status name, as ``fop solve``'s ``outcome``."""
    if status == "optimal":
        return "optimal"
    if status in ("infeasible", "practically_infeasible"):
        return "infeasible"
    return "error"


def _contact_fields(c, i):
    """(position, normal, tangent, mu, torsion, max_normal, min_normal) of a fop.Contact or a
    dict with those keys."""
    if isinstance(c, Contact):
        get = lambda k: getattr(c, k)  # noqa: E731
    elif isinstance(c, dict):
        unknown = set(c) - {"position", "normal", "tangent", "mu", "torsion", "max_normal",
                            "min_normal"}
        if unknown:
            raise ValueError(f"contacts[{i}]: unknown keys {sorted(unknown)}")
        get = c.get
    else:
        raise TypeError(f"contacts[{i}]: expected a fop.Contact or a dict, got {type(c).__name__}")
    opt = lambda k: None if get(k) is None else _number(get(k), f"contacts[{i}].{k}")  # noqa: E731
    tangent = get("tangent")
    return (
        _real(get("position"), (3,), f"contacts[{i}].position"),
        _real(get("normal"), (3,), f"contacts[{i}].normal"),
        None if tangent is None else _real(tangent, (3,), f"contacts[{i}].tangent"),
        _number(get("mu"), f"contacts[{i}].mu"),
        opt("torsion"),
        opt("max_normal"),
        opt("min_normal"),
    )


class FopdClient:
    """A blocking client holding one session (a registered grasp). Use it as a context
    manager, or call ``close()``: closing unregisters the session at once."""

    def __init__(self, service: str = "fopd", timeout: float = 2.0, connect_timeout: float = 20.0,
                 ipc_root=None):
        """``ipc_root``: the daemon's iceoryx2 root directory (its ``--ipc-root``; None:
        iceoryx2's default, ``/tmp/iceoryx2/``). The client must run as the daemon's user:
        iceoryx2 shares memory only between processes of one user."""
        self.timeout = timeout
        builder = iox2.NodeBuilder.new()
        if ipc_root is not None:
            cfg = iox2.config.default()
            cfg.global_cfg.root_path = iox2.Path.new(str(ipc_root).rstrip("/") + "/")
            builder = builder.config(cfg)
        try:
            self.node = builder.create(iox2.ServiceType.Ipc)
        except Exception as e:
            raise FopdError(f"cannot create an iceoryx2 node ({e}); if the daemon runs as another "
                            "user, run this client as that user (iceoryx2 shares memory only "
                            "between processes of one user)") from e
        deadline = time.monotonic() + connect_timeout
        while True:
            try:
                self.service = (
                    self.node.service_builder(iox2.ServiceName.new(service + "/rpc"))
                    .request_response(Request, Response)
                    .open()
                )
                break
            except Exception as e:  # the daemon may still be starting
                if time.monotonic() > deadline:
                    raise FopdError(f"no fopd service {service!r}: {e}") from e
                time.sleep(0.05)
        self.client = self.service.client_builder().create()
        self.wake_name = service + "/wake"
        self.wake = None
        self._open_wake()
        self.seq = 0
        self.session = 0
        self.num_contacts = 0
        self.server_event_mode = True
        self.register_request = None

    def _open_wake(self):
        """Opens the daemon's wake event if it exists yet: a daemon that is still starting
        may offer its request service a moment before its wake event."""
        try:
            wake = self.node.service_builder(iox2.ServiceName.new(self.wake_name)).event().open()
            self.wake = wake.notifier_builder().create()
        except Exception:
            self.wake = None

    def _call(self, req: Request) -> Response:
        self.seq += 1
        req.seq = self.seq
        pending = self.client.loan_uninit().write_payload(req).send()
        if self.server_event_mode and self.wake is None:
            self._open_wake()
        if self.server_event_mode and self.wake is not None:
            self.wake.notify()
        deadline = time.monotonic() + self.timeout
        retry_wake = time.monotonic() + 0.02
        while True:
            response = pending.receive()
            if self.server_event_mode and self.wake is None and time.monotonic() > retry_wake:
                # An event-mode daemon sleeps until notified: keep looking for its wake event.
                retry_wake = time.monotonic() + 0.02
                self._open_wake()
                if self.wake is not None:
                    self.wake.notify()
            if response is not None:
                out = Response()
                ctypes.pointer(out)[0] = response.payload().contents
                return out
            if time.monotonic() > deadline:
                raise FopdError("timed out waiting for the daemon")
            time.sleep(0)

    @staticmethod
    def _check(r: Response, what: str):
        code = CODES.get(r.code, f"code:{r.code}")
        if code != "ok":
            message = r.message.split(b"\0", 1)[0].decode("utf-8", "replace")
            raise FopdError(
                f"{what} rejected ({code}): {message}",
                code=code,
                contact=r.error_contact if r.error_contact >= 0 else None,
                field=FIELDS.get(r.error_field),
            )

    @staticmethod
    def _result(r: Response) -> DaemonResult:
        n = min(r.forces.len, MAX_CONTACTS)
        forces = np.array([list(r.forces.data[i]) for i in range(n)], dtype=np.float64)
        status = STATUS_NAMES[r.status] if r.status < len(STATUS_NAMES) - 1 else f"status:{r.status}"
        return DaemonResult(
            status=status,
            outcome=_outcome(status),
            value=r.value,
            lower_bound=r.lower_bound,
            f_max=r.f_max,
            dual=np.array(list(r.dual)),
            forces_global=forces.reshape(n, 6),
            newton_steps=r.newton_steps,
            phase1_steps=r.phase1_steps,
            warm_started=bool(r.warm_started),
            solve_ns=r.solve_ns,
            session=r.session,
            server_mode="event" if r.server_mode == 1 else "busy",
        )

    def register(self, contacts, wrench, objective="max_force", rel_tol=0.0, abs_tol=0.0,
                 max_newton_steps=0, warm_start=True, method="auto",
                 warm_start_max_steps=0) -> DaemonResult:
        """Registers a grasp (a list of ``fop.Contact`` or dicts with the same keys) and
        returns the first solve. ``rel_tol``/``abs_tol``/``max_newton_steps`` 0 mean the
        daemon's defaults; ``max_newton_steps`` is an integer (at most the daemon's
        ``newton_step_cap``), ``warm_start`` a bool, ``method`` a name of ``METHODS`` (as for
        ``fop.solve``), ``warm_start_max_steps`` an integer (0: the library's default; at
        most the cap). Every argument is checked before
        anything is sent. Replaces this client's previous session, if any."""
        contacts = list(contacts)
        if not 1 <= len(contacts) <= MAX_CONTACTS:
            raise ValueError(f"contacts: expected 1 to {MAX_CONTACTS} contacts, got {len(contacts)}")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
        steps = _count(max_newton_steps, "max_newton_steps", 2**32 - 1)
        warm_steps = _count(warm_start_max_steps, "warm_start_max_steps", 2**32 - 1)
        if not isinstance(method, str) or method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        warm = _flag(warm_start, "warm_start")
        rel = _number(rel_tol, "rel_tol")
        abs_ = _number(abs_tol, "abs_tol")
        wrench = _real(wrench, (6,), "wrench")
        fields = [_contact_fields(c, i) for i, c in enumerate(contacts)]
        self.close()
        req = Request()
        req.kind = KIND_REGISTER
        req.wrench = Vec6(*wrench)
        req.objective = OBJECTIVES.index(objective)
        req.rel_tol = rel
        req.abs_tol = abs_
        req.max_newton_steps = steps
        req.upper_target = math.nan
        req.lower_target = math.nan
        req.warm_start = 1 if warm else 0
        req.warm_start_max_steps = warm_steps
        req.method = METHODS[method]
        req.pose[6] = 1.0
        for i, f in enumerate(fields):
            position, normal, tangent, mu, torsion, max_normal, min_normal = f
            m = req.contacts.data[i]
            m.position = Vec3(*position)
            m.normal = Vec3(*normal)
            m.mu = mu
            flags = 0
            if tangent is not None:
                flags |= CONTACT_HAS_TANGENT
                m.tangent = Vec3(*tangent)
            if torsion is not None:
                m.model, m.torsion = 1, torsion
            if max_normal is not None:
                flags |= CONTACT_HAS_MAX_NORMAL
                m.max_normal = max_normal
            if min_normal is not None:
                flags |= CONTACT_HAS_MIN_NORMAL
                m.min_normal = min_normal
            m.flags = flags
        req.contacts.len = len(contacts)
        self.server_event_mode = True
        r = self._call(req)
        self._check(r, "register")
        self.register_request = req
        self.session = r.session
        self.num_contacts = len(contacts)
        self.server_event_mode = r.server_mode == 1
        return self._result(r)

    def solve(self, wrench, pose=None) -> DaemonResult:
        """Solves the registered grasp for a wrench (6,), re-registering if the daemon
        restarted. ``pose`` (7,): the object's pose in the world (x, y, z, qx, qy, qz, qw),
        optional, used only for the daemon's Foxglove scene."""
        if self.session == 0:
            raise FopdError("no registered grasp: call register() first")
        w = _real(wrench, (6,), "wrench")
        p = None if pose is None else _real(pose, (7,), "pose")
        for _ in range(2):
            req = Request()
            req.kind = KIND_SOLVE
            req.session = self.session
            req.wrench = Vec6(*w)
            req.pose[6] = 1.0
            if p is not None:
                req.flags = FLAG_POSE
                req.pose = Vec7(*p)
            r = self._call(req)
            if CODES.get(r.code) == "unknown_session" and self.register_request is not None:
                self._reregister()
                continue
            self._check(r, "solve")
            return self._result(r)
        raise FopdError("session lost twice")

    def close(self):
        """Unregisters the session at once (the daemon also frees the slot of a vanished
        client, but an explicit unregister is immediate and logged). Idempotent."""
        if self.session == 0:
            return
        req = Request()
        req.kind = KIND_UNREGISTER
        req.session = self.session
        req.pose[6] = 1.0
        self.register_request = None
        self.session = 0
        self._check(self._call(req), "unregister")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _reregister(self):
        r = self._call(self.register_request)
        self._check(r, "re-register")
        self.session = r.session


def check_balance(contacts, forces_global, wrench):
    """max |Σ (f_i, p_i × f_i + m_i) + w| for ``fop.Contact``s and (M, 6) global forces."""
    res = np.asarray(wrench, dtype=np.float64).copy()
    for c, f in zip(contacts, forces_global):
        res[:3] += f[:3]
        res[3:] += np.cross(c.position, f[:3]) + f[3:]
    return float(np.max(np.abs(res)))


def cone_violation(contact, f):
    """How far a global force (3,) lies outside a point contact's friction cone (0 if inside)."""
    n = contact.normal / np.linalg.norm(contact.normal)
    fn = float(np.dot(f[:3], n))
    ft = f[:3] - fn * n
    return max(0.0, float(np.linalg.norm(ft)) - contact.mu * fn)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="fopd client round trip")
    ap.add_argument("--service", default="fopd")
    ap.add_argument("--check", action="store_true", help="verify the answers, exit 1 on failure")
    ap.add_argument("--count", type=int, default=50)
    args = ap.parse_args(argv)
    iox2.set_log_level(iox2.LogLevel.Error)

    contacts = [
        Contact((0.04, 0.01, 0.0), (-1.0, 0.0, 0.0), 0.5),
        Contact((-0.04, 0.01, 0.0), (1.0, 0.0, 0.0), 0.5),
        Contact((0.0, -0.04, 0.0), (0.0, 1.0, 0.0), 0.5),
    ]
    gravity = (0.0, 0.0, -4.905, 0.0, 0.0, 0.0)
    failures = []
    with FopdClient(args.service) as client:
        first = client.register(contacts, gravity)
        print(f"registered session {first.session} ({first.server_mode} server): "
              f"{first.status} F_max = {first.value:.6f} N")
        r = first
        for k in range(args.count):
            s = k * 0.05
            w = (0.3 * math.sin(s), 0.2 * math.cos(s), -4.905, 0.0, 0.0, 0.002 * math.sin(s))
            # Every other solve also sends the object's pose (for the daemon's Foxglove scene).
            pose = (0.1 * math.sin(s), 0.0, 0.2, 0.0, 0.0, math.sin(s / 2), math.cos(s / 2))
            r = client.solve(w, pose=pose if k % 2 else None)
            if not args.check:
                continue
            if r.status != "optimal":
                failures.append(f"request {k}: status {r.status}")
                continue
            if r.forces_global.shape != (len(contacts), 6):
                failures.append(f"request {k}: forces of shape {r.forces_global.shape}")
                continue
            bal = check_balance(contacts, r.forces_global, w)
            cone = max(cone_violation(c, f) for c, f in zip(contacts, r.forces_global))
            fmax = float(np.max(np.linalg.norm(r.forces_global[:, :3], axis=1)))
            if bal > 1e-6:
                failures.append(f"request {k}: force balance residual {bal}")
            if cone > 1e-6 * max(1.0, fmax):
                failures.append(f"request {k}: friction cone violated by {cone}")
            if not (r.lower_bound <= r.value <= r.lower_bound * (1 + 1.001e-3) + 1e-9):
                failures.append(f"request {k}: bound {r.lower_bound} vs value {r.value}")
            if abs(fmax - r.value) > 1e-6 * max(1.0, fmax):
                failures.append(f"request {k}: max force {fmax} != value {r.value}")
        print(f"solved {args.count} wrenches; last: {r.status} F_max = {r.value:.6f} N, "
              f"bound {r.lower_bound:.6f}, {r.newton_steps} Newton steps, "
              f"{r.solve_ns / 1e3:.1f} µs server solve time")

        if args.check:
            bad = FopdClient(args.service)
            garbage = [{"position": c.position, "normal": c.normal, "mu": c.mu} for c in contacts]
            garbage[1]["mu"] = math.nan
            try:
                bad.register(garbage, gravity)
                failures.append("a NaN friction coefficient was accepted")
            except FopdError as e:
                if "contacts[1]" not in str(e) or "mu" not in str(e) or e.contact != 1 or e.field != "mu":
                    failures.append(f"garbage rejection does not name the field: {e} ({e.contact}, {e.field})")
                else:
                    print(f"garbage request rejected as expected: {e}")
    for f in failures:
        print("FAIL:", f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
