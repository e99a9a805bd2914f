#!/usr/bin/env python3
"""Checks `fop replay --export` against the fopd log it was made from.

    check_export.py LOG.mcap BAG.mcap TABLE.csv TABLE.jsonl

The source log is read with the `mcap` package (its JSON topics /fopd/request and
/fopd/response). The ROS 2 bag is read twice, with `rosbags` (AnyReader, types from the
bag's own ros2msg schemas) and with `mcap-ros2-support` (its CDR decoder), and both must give
exactly the logged values: per solve the request wrench and every contact's force and moment,
stamped with the request's receive time, the arrow markers from the contact points, and the
transforms. The schema texts must be those rosbags generates for ROS 2 Jazzy. The CSV and
JSON Lines tables must have one row per logged solve with the logged values.

A solve is a register or solve request with an `ok` response that is not a carried-over
registration (crates/fop-log/src/export/mod.rs). Exits 1 with a message on the first difference.
"""

import csv
import json
import math
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

ARROW_M_PER_N = 0.01


def fail(msg):
    print(f"check_export: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def num(v):
    """A logged number: finite numbers as they are, NaN/inf as strings."""
    if isinstance(v, str):
        return {"NaN": math.nan, "inf": math.inf, "-inf": -math.inf}[v]
    return float(v)


def held_forces(r):
    """The forces that hold the object: all when the logged f_max is finite, else none."""
    if not math.isfinite(num(r["f_max"])):
        return []
    return [[num(x) for x in f] for f in r["forces"]]


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def read_source(path):
    """The logged solves, in log order, with the sessions' contact positions."""
    requests, responses = [], {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(
            topics=["/fopd/request", "/fopd/response"]
        ):
            doc = json.loads(message.data)
            if channel.topic == "/fopd/request":
                requests.append(doc)
            else:
                responses[doc["id"]] = doc
    solves, positions = [], {}
    for q in requests:
        r = responses.get(q["id"])
        if q.get("carried_over") or r is None:
            continue
        if q["kind"] not in ("register", "solve") or r["code"] != "ok":
            continue
        if q["kind"] == "register":
            positions[r["session"]] = [
                [num(x) for x in c["position"]] for c in q["grasp"]["contacts"]
            ]
        solves.append((q, r))
    if not solves:
        fail(f"{path}: no solves in the source log")
    return solves, positions


def read_rosbags(bag):
    """(topic, log time, message as plain data) with rosbags."""
    out = []
    with AnyReader([Path(bag)]) as reader:
        for conn in reader.connections:
            if conn.msgtype not in (
                "geometry_msgs/msg/WrenchStamped",
                "visualization_msgs/msg/MarkerArray",
                "tf2_msgs/msg/TFMessage",
            ):
                fail(f"rosbags: unexpected type {conn.msgtype} on {conn.topic}")
        for conn, t, raw in reader.messages():
            out.append((conn.topic, t, plain(reader.deserialize(raw, conn.msgtype))))
    return out


def read_mcap_ros2(bag):
    """(topic, log time, message as plain data) with mcap-ros2-support."""
    out = []
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            fail(f"profile is {header.profile!r}, not ros2")
        summary = reader.get_summary()
        for ch in summary.channels.values():
            if ch.message_encoding != "cdr":
                fail(f"{ch.topic}: message encoding {ch.message_encoding}")
            if "offered_qos_profiles" not in ch.metadata:
                fail(f"{ch.topic}: no offered_qos_profiles")
            schema = summary.schemas[ch.schema_id]
            if schema.encoding != "ros2msg":
                fail(f"{ch.topic}: schema encoding {schema.encoding}")
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out.append((channel.topic, message.log_time, plain(decoded)))
    return out


def plain(m):
    """A decoded message (either reader's classes) as dicts, lists and numbers."""
    if isinstance(m, (bool, int, float, str)):
        return m
    if isinstance(m, (bytes, bytearray)):
        return list(m)
    if hasattr(m, "tolist"):  # numpy arrays of rosbags
        return m.tolist()
    if isinstance(m, (list, tuple)):
        return [plain(x) for x in m]
    fields = getattr(m, "__dataclass_fields__", None) or getattr(m, "__slots__", None)
    if fields is None:
        fields = [k for k in vars(m) if not k.startswith("_")]
    # ROS 2 field names are lower case; upper-case names are constants (rosbags lists them).
    return {k: plain(getattr(m, k)) for k in fields if not k.startswith("_") and not k.isupper()}


def by_topic(messages):
    """Messages per topic in bag order (the readers may order equal times differently)."""
    out = {}
    for topic, t, m in messages:
        out.setdefault(topic, []).append((t, m))
    return out


def stamp_ns(header):
    return header["stamp"]["sec"] * 1_000_000_000 + header["stamp"]["nanosec"]


def vec(v):
    return [v["x"], v["y"], v["z"]]


def check_bag(messages, solves, positions, who):
    by_topic = {}
    for topic, t, m in messages:
        by_topic.setdefault(topic, []).append((t, m))
    seen = {}
    markers = {}
    for t, m in by_topic.get("/fopd/markers", []):
        markers[(t, m["markers"][0]["ns"])] = m
    for q, r in solves:
        s = r["session"]
        k = seen.get(s, 0)
        seen[s] = k + 1
        t_ns = q["t_ns"]
        wt = f"/fopd/session_{s}/wrench"
        try:
            t, m = by_topic[wt][k]
        except (KeyError, IndexError):
            fail(f"{who}: {wt} has no message #{k}")
        if t != t_ns or stamp_ns(m["header"]) != t_ns:
            fail(f"{who}: {wt} #{k}: time {t}/{stamp_ns(m['header'])}, log {t_ns}")
        if m["header"]["frame_id"] != f"fopd/object-{s}":
            fail(f"{who}: {wt} frame {m['header']['frame_id']}")
        got = vec(m["wrench"]["force"]) + vec(m["wrench"]["torque"])
        want = [num(x) for x in q["wrench"]]
        if not all(same(a, b) for a, b in zip(got, want)):
            fail(f"{who}: {wt} #{k}: {got} != logged {want}")
        forces = held_forces(r)
        for i, f in enumerate(forces):
            ct = f"/fopd/session_{s}/contact_{i}/wrench"
            t, m = by_topic[ct][k]
            got = vec(m["wrench"]["force"]) + vec(m["wrench"]["torque"])
            if t != t_ns or stamp_ns(m["header"]) != t_ns:
                fail(f"{who}: {ct} #{k}: time {t}, log {t_ns}")
            if not all(same(a, b) for a, b in zip(got, f)):
                fail(f"{who}: {ct} #{k}: {got} != logged {f}")
        if forces:
            m = markers.get((t_ns, f"fopd/session_{s}"))
            if m is None or len(m["markers"]) < len(forces):
                fail(f"{who}: no arrows for the solve at {t_ns}")
            arrows = m["markers"]
            for i, (p, f) in enumerate(zip(positions[s], forces)):
                a = arrows[i]
                end = [p[j] + f[j] * ARROW_M_PER_N for j in range(3)]
                pts = [vec(x) for x in a["points"]]
                if a["id"] != i or a["action"] != 0 or a["type"] != 0 or pts != [p, end]:
                    fail(f"{who}: arrow {i} at {t_ns}: {a['id']} {pts} != {[p, end]}")
    n_wrench = sum(len(v) for t, v in by_topic.items() if t.endswith("/wrench"))
    n_expected = sum(1 + len(held_forces(r)) for _, r in solves)
    if n_wrench != n_expected:
        fail(f"{who}: {n_wrench} wrench messages, expected {n_expected}")
    tf = by_topic.get("/tf", [])
    if not tf or tf[0][1]["transforms"][0]["header"]["frame_id"] != "world":
        fail(f"{who}: no world -> object transform on /tf")
    print(f"{who}: {len(solves)} solves, {len(messages)} messages equal to the log")


def check_schemas(bag):
    store = get_typestore(Stores.ROS2_JAZZY)
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    for schema in summary.schemas.values():
        want, _ = store.generate_msgdef(schema.name, ros_version=2)
        if schema.data.decode() != want:
            fail(f"schema {schema.name} differs from the ROS 2 Jazzy definition")
    print(f"schemas: {sorted(s.name for s in summary.schemas.values())} as in ROS 2 Jazzy")


def check_table(rows, solves, what):
    if len(rows) != len(solves):
        fail(f"{what}: {len(rows)} rows for {len(solves)} logged solves")

    def val(row, key):
        v = row.get(key)
        if v is None or v == "":
            return None
        return float(v)

    for n, (row, (q, r)) in enumerate(zip(rows, solves)):
        if int(row["t_ns"]) != q["t_ns"] or int(row["session"]) != r["session"]:
            fail(f"{what} row {n}: time/session {row['t_ns']}/{row['session']}")
        if row["status"] != r["status"] or int(row["newton_steps"]) != r["newton_steps"]:
            fail(f"{what} row {n}: status/steps")
        for key in ("value", "lower_bound", "f_max"):
            got, want = val(row, key), num(r[key])
            if got is None:
                if math.isfinite(want):
                    fail(f"{what} row {n}: {key} missing, logged {want}")
            elif not same(got, want):
                fail(f"{what} row {n}: {key} {got} != {want}")
        for k, name in enumerate(["fx", "fy", "fz", "tx", "ty", "tz"]):
            if not same(val(row, f"wrench_{name}"), num(q["wrench"][k])):
                fail(f"{what} row {n}: wrench_{name}")
        forces = held_forces(r)
        for i, f in enumerate(forces):
            for k, name in enumerate(["fx", "fy", "fz", "mx", "my", "mz"]):
                if not same(val(row, f"c{i}_{name}"), f[k]):
                    fail(f"{what} row {n}: c{i}_{name} {val(row, f'c{i}_{name}')} != {f[k]}")
        if not forces and val(row, "c0_fx") is not None:
            fail(f"{what} row {n}: forces for a solve whose forces do not hold the object")
    print(f"{what}: {len(rows)} rows, one per logged solve, equal to the log")


def main():
    if len(sys.argv) != 5:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    log, bag, table_csv, table_jsonl = sys.argv[1:]
    solves, positions = read_source(log)
    check_schemas(bag)
    a = read_rosbags(bag)
    b = read_mcap_ros2(bag)
    check_bag(a, solves, positions, "rosbags")
    check_bag(b, solves, positions, "mcap-ros2-support")
    if by_topic(a) != by_topic(b):
        fail("rosbags and mcap-ros2-support decode the bag differently")
    print("rosbags and mcap-ros2-support: identical messages")
    with open(table_csv, newline="") as f:
        check_table(list(csv.DictReader(f)), solves, "csv")
    with open(table_jsonl) as f:
        check_table([json.loads(line) for line in f if line.strip()], solves, "jsonl")
    print("export check passed")


if __name__ == "__main__":
    main()
