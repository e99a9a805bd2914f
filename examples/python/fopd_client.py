"""Python client for the fopd daemon over iceoryx2 (PyPI package ``iceoryx2==0.10.0``).

The ctypes structures below mirror the byte layout documented in ``crates/fopd/src/msg.rs``
(sizes and offsets are asserted at import time). Usage as a library::

    from fopd_client import FopdClient, point_contact
    c = FopdClient("fopd")
    c.register([point_contact((0.05, 0, 0), (-1, 0, 0), 0.5), ...], wrench)
    r = c.solve(wrench)          # -> dict(status, value, lower_bound, forces, ...)

Run as a script (``--check``) it registers a grasp, solves a few wrenches and verifies the
answers physically (force balance, friction cones, certified bound), and that a garbage
request is rejected with a message naming the field; it exits non-zero on any failure.
"""

import argparse
import ctypes
import math
import sys
import time

import iceoryx2 as iox2

MAX_CONTACTS = 32
MESSAGE_LEN = 92

KIND_REGISTER, KIND_SOLVE, KIND_UNREGISTER = 1, 2, 3
FLAG_NOTIFY, FLAG_POSE = 1, 2
CONTACT_HAS_TANGENT, CONTACT_HAS_MAX_NORMAL, CONTACT_HAS_MIN_NORMAL = 1, 2, 4
CODES = {0: "ok", 1: "invalid", 2: "unknown_session", 3: "too_many_contacts",
         4: "server_full", 5: "bad_kind"}
STATUSES = {0: "unsolved", 1: "optimal", 2: "infeasible", 3: "practically_infeasible",
            4: "upper_target_met", 5: "lower_target_exceeded", 6: "iteration_limit",
            7: "numerical_trouble"}
OBJECTIVES = {"max_force": 0, "sum_force": 1, "sum_squares": 2, "max_normal": 3}

Vec3 = ctypes.c_double * 3
Vec6 = ctypes.c_double * 6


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
        ("reserved", ctypes.c_uint64),
        ("wrench", Vec6),
        ("objective", ctypes.c_uint32),
        ("max_newton_steps", ctypes.c_uint32),
        ("rel_tol", ctypes.c_double),
        ("abs_tol", ctypes.c_double),
        ("upper_target", ctypes.c_double),
        ("lower_target", ctypes.c_double),
        ("warm_start", ctypes.c_uint32),
        ("reserved2", ctypes.c_uint32),
        ("pose", ctypes.c_double * 7),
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


def point_contact(position, normal, mu, max_normal=None, min_normal=None, torsion=None):
    """A contact as a dict (``torsion`` makes it a soft contact)."""
    return {"position": position, "normal": normal, "mu": mu, "torsion": torsion,
            "max_normal": max_normal, "min_normal": min_normal}


class FopdError(Exception):
    """The daemon rejected a request, or did not answer."""


class FopdClient:
    """A blocking client; one session (registered grasp) per client."""

    def __init__(self, service: str, timeout: float = 2.0, connect_timeout: float = 20.0):
        self.timeout = timeout
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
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
        try:
            wake = self.node.service_builder(iox2.ServiceName.new(service + "/wake")).event().open()
            self.wake = wake.notifier_builder().create()
        except Exception:
            self.wake = None
        self.seq = 0
        self.session = 0
        self.server_event_mode = True
        self.register_request = None

    def _call(self, req: Request) -> Response:
        self.seq += 1
        req.seq = self.seq
        pending = self.client.loan_uninit().write_payload(req).send()
        if self.server_event_mode and self.wake is not None:
            self.wake.notify()
        deadline = time.monotonic() + self.timeout
        while True:
            response = pending.receive()
            if response is not None:
                out = Response()
                ctypes.pointer(out)[0] = response.payload().contents
                return out
            if time.monotonic() > deadline:
                raise FopdError("timed out waiting for the daemon")
            time.sleep(0)

    @staticmethod
    def _result(r: Response) -> dict:
        n = min(r.forces.len, MAX_CONTACTS)
        return {
            "code": CODES.get(r.code, f"code:{r.code}"),
            "status": STATUSES.get(r.status, f"status:{r.status}"),
            "value": r.value,
            "lower_bound": r.lower_bound,
            "f_max": r.f_max,
            "dual": list(r.dual),
            "newton_steps": r.newton_steps,
            "solve_ns": r.solve_ns,
            "session": r.session,
            "server_mode": "event" if r.server_mode == 1 else "busy",
            "error_contact": r.error_contact,
            "message": r.message.decode("utf-8", "replace"),
            "forces": [list(r.forces.data[i]) for i in range(n)],
        }

    def register(self, contacts, wrench, objective="max_force", rel_tol=0.0):
        """Registers a grasp; returns the first solve's result dict."""
        if len(contacts) > MAX_CONTACTS:
            raise FopdError(f"contacts: at most {MAX_CONTACTS}")
        req = Request()
        req.kind = KIND_REGISTER
        req.wrench = Vec6(*wrench)
        req.objective = OBJECTIVES[objective]
        req.rel_tol = rel_tol
        req.upper_target = math.nan
        req.lower_target = math.nan
        req.warm_start = 1
        req.pose[6] = 1.0
        for i, c in enumerate(contacts):
            m = req.contacts.data[i]
            m.position = Vec3(*c["position"])
            m.normal = Vec3(*c["normal"])
            m.mu = c["mu"]
            flags = 0
            if c.get("torsion") is not None:
                m.model, m.torsion = 1, c["torsion"]
            if c.get("max_normal") is not None:
                flags |= CONTACT_HAS_MAX_NORMAL
                m.max_normal = c["max_normal"]
            if c.get("min_normal") is not None:
                flags |= CONTACT_HAS_MIN_NORMAL
                m.min_normal = c["min_normal"]
            m.flags = flags
        req.contacts.len = len(contacts)
        self.register_request = req
        self.server_event_mode = True
        r = self._result(self._call(req))
        if r["code"] != "ok":
            raise FopdError(f"rejected ({r['code']}): {r['message']}")
        self.session = r["session"]
        self.server_event_mode = r["server_mode"] == "event"
        return r

    def solve(self, wrench, pose=None):
        """Solves the registered grasp for a wrench (re-registers if the daemon restarted).

        ``pose`` (x, y, z, qx, qy, qz, qw), the object's pose in the world, is optional; the
        daemon only uses it to draw the Foxglove scene.
        """
        for _ in range(2):
            req = Request()
            req.kind = KIND_SOLVE
            req.session = self.session
            req.wrench = Vec6(*wrench)
            req.pose[6] = 1.0
            if pose is not None:
                req.flags = FLAG_POSE
                req.pose = (ctypes.c_double * 7)(*pose)
            r = self._result(self._call(req))
            if r["code"] == "unknown_session" and self.register_request is not None:
                self._reregister()
                continue
            if r["code"] != "ok":
                raise FopdError(f"rejected ({r['code']}): {r['message']}")
            return r
        raise FopdError("session lost twice")

    def close(self):
        """Releases the session at once (the daemon frees the slot of a vanished client
        port too, but an explicit unregister is immediate and logged)."""
        if self.session == 0:
            return
        req = Request()
        req.kind = KIND_UNREGISTER
        req.session = self.session
        req.pose[6] = 1.0
        self.register_request = None
        self.session = 0
        r = self._result(self._call(req))
        if r["code"] != "ok":
            raise FopdError(f"unregister rejected ({r['code']}): {r['message']}")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _reregister(self):
        r = self._result(self._call(self.register_request))
        if r["code"] != "ok":
            raise FopdError(f"re-register rejected ({r['code']}): {r['message']}")
        self.session = r["session"]


def check_balance(contacts, forces, wrench):
    """max |Σ (f_i, p_i × f_i + m_i) + w|."""
    res = list(wrench)
    for c, f in zip(contacts, forces):
        p = c["position"]
        res[0] += f[0]
        res[1] += f[1]
        res[2] += f[2]
        res[3] += p[1] * f[2] - p[2] * f[1] + f[3]
        res[4] += p[2] * f[0] - p[0] * f[2] + f[4]
        res[5] += p[0] * f[1] - p[1] * f[0] + f[5]
    return max(abs(x) for x in res)


def cone_violation(contact, f):
    """How far a force lies outside its friction cone (0 if inside)."""
    n = contact["normal"]
    nn = math.sqrt(sum(x * x for x in n))
    n = [x / nn for x in n]
    fn = sum(f[k] * n[k] for k in range(3))
    ft = [f[k] - fn * n[k] for k in range(3)]
    return max(0.0, math.sqrt(sum(x * x for x in ft)) - contact["mu"] * fn)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--service", default="fopd")
    ap.add_argument("--check", action="store_true", help="verify the answers, exit 1 on failure")
    ap.add_argument("--count", type=int, default=50)
    args = ap.parse_args()
    iox2.set_log_level(iox2.LogLevel.Error)

    contacts = [
        point_contact((0.04, 0.01, 0.0), (-1.0, 0.0, 0.0), 0.5),
        point_contact((-0.04, 0.01, 0.0), (1.0, 0.0, 0.0), 0.5),
        point_contact((0.0, -0.04, 0.0), (0.0, 1.0, 0.0), 0.5),
    ]
    gravity = (0.0, 0.0, -4.905, 0.0, 0.0, 0.0)
    client = FopdClient(args.service)
    first = client.register(contacts, gravity)
    print(f"registered session {first['session']} ({first['server_mode']} server): "
          f"{first['status']} F_max = {first['value']:.6f} N")
    failures = []
    for k in range(args.count):
        s = k * 0.05
        w = (0.3 * math.sin(s), 0.2 * math.cos(s), -4.905, 0.0, 0.0, 0.002 * math.sin(s))
        # Every other solve also sends the object's pose (for the daemon's Foxglove scene).
        pose = (0.1 * math.sin(s), 0.0, 0.2, 0.0, 0.0, math.sin(s / 2), math.cos(s / 2))
        r = client.solve(w, pose=pose if k % 2 else None)
        if not args.check:
            continue
        if r["status"] != "optimal":
            failures.append(f"request {k}: status {r['status']}")
            continue
        if len(r["forces"]) != len(contacts):
            failures.append(f"request {k}: {len(r['forces'])} forces")
            continue
        bal = check_balance(contacts, r["forces"], w)
        cone = max(cone_violation(c, f) for c, f in zip(contacts, r["forces"]))
        fmax = max(math.sqrt(sum(x * x for x in f[:3])) for f in r["forces"])
        if bal > 1e-6:
            failures.append(f"request {k}: force balance residual {bal}")
        if cone > 1e-6 * max(1.0, fmax):
            failures.append(f"request {k}: friction cone violated by {cone}")
        if not (r["lower_bound"] <= r["value"] <= r["lower_bound"] * (1 + 1.001e-3) + 1e-9):
            failures.append(f"request {k}: bound {r['lower_bound']} vs value {r['value']}")
        if abs(fmax - r["value"]) > 1e-6 * max(1.0, fmax):
            failures.append(f"request {k}: max force {fmax} != value {r['value']}")
    print(f"solved {args.count} wrenches; last: {r['status']} F_max = {r['value']:.6f} N, "
          f"bound {r['lower_bound']:.6f}, {r['newton_steps']} Newton steps, "
          f"{r['solve_ns'] / 1e3:.1f} µs server solve time")

    if args.check:
        bad = FopdClient(args.service)
        garbage = [dict(c) for c in contacts]
        garbage[1]["mu"] = math.nan
        try:
            bad.register(garbage, gravity)
            failures.append("a NaN friction coefficient was accepted")
        except FopdError as e:
            if "contacts[1]" not in str(e) or "mu" not in str(e):
                failures.append(f"garbage rejection does not name the field: {e}")
            else:
                print(f"garbage request rejected as expected: {e}")
    client.close()
    for f in failures:
        print("FAIL:", f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
