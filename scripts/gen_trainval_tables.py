#!/usr/bin/env python3
"""Write a synthetic nuScenes v1.0 table set of trainval size, for the table-load benchmark (docs/data.md).

The records have the fields, field order, value kinds and JSON layout of the real v1.0 tables (Python
json.dump(..., indent=2): two-space indentation, one array element per line, floats as repr()); the counts
default to those of v1.0-trainval (docs/data-eval.md §7):

  scene 850, sample 34,149 (40-41 per scene), sample_data 2.57 M (12 key frames per sample + 65 sweeps between
  two key frames: cameras 12 Hz, LIDAR_TOP 20 Hz, radars ~13 Hz; the real table has 2.63 M),
  ego_pose one per sample_data (same token, as in nuScenes),
  calibrated_sensor 850 x 12 = 10,200, sample_annotation ~1.17 M, instance 64,386, category 23, log 68,
  sensor 12, visibility 4, attribute 8.

Geometry is plausible but not a real drive (poses on a smooth path, cameras with the usual intrinsics); the
tables are internally consistent (every token resolves, linked lists are complete), so `sparseworld data check
--metadata-only` accepts them. Only the Python standard library is used; the output is streamed scene by
scene, so memory stays small. Usage:

  nice -n 10 /usr/bin/python3 scripts/gen_trainval_tables.py --out /work/tmp/trainval [--scenes 850] [--seed 0]

writes <out>/v1.0-trainval/*.json (about 3.1 GB at full size).
"""
import argparse
import math
import os
import random
import sys
import time

CAMS = ["CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"]
RADARS = ["RADAR_FRONT", "RADAR_FRONT_LEFT", "RADAR_FRONT_RIGHT", "RADAR_BACK_LEFT", "RADAR_BACK_RIGHT"]
CHANNELS = CAMS + ["LIDAR_TOP"] + RADARS
# sweeps between two key frames (0.5 s): cameras 12 Hz, lidar 20 Hz, radars 13 Hz (RADAR_FRONT one more)
SWEEPS = {**{c: 5 for c in CAMS}, "LIDAR_TOP": 9, **{r: 5 for r in RADARS}, "RADAR_FRONT": 6}
CAM_YAW = {"CAM_FRONT": 0.0, "CAM_FRONT_RIGHT": -55.0, "CAM_FRONT_LEFT": 55.0, "CAM_BACK": 180.0,
           "CAM_BACK_LEFT": 110.0, "CAM_BACK_RIGHT": -110.0}
CATEGORIES = [
    "animal", "human.pedestrian.adult", "human.pedestrian.child", "human.pedestrian.construction_worker",
    "human.pedestrian.personal_mobility", "human.pedestrian.police_officer", "human.pedestrian.stroller",
    "human.pedestrian.wheelchair", "movable_object.barrier", "movable_object.debris",
    "movable_object.pushable_pullable", "movable_object.trafficcone", "static_object.bicycle_rack",
    "vehicle.bicycle", "vehicle.bus.bendy", "vehicle.bus.rigid", "vehicle.car", "vehicle.construction",
    "vehicle.emergency.ambulance", "vehicle.emergency.police", "vehicle.motorcycle", "vehicle.trailer",
    "vehicle.truck"]
ATTRIBUTES = ["vehicle.moving", "vehicle.stopped", "vehicle.parked", "cycle.with_rider", "cycle.without_rider",
              "pedestrian.sitting_lying_down", "pedestrian.standing", "pedestrian.moving"]
LOCATIONS = ["singapore-onenorth", "boston-seaport", "singapore-queenstown", "singapore-hollandvillage"]

rng = random.Random(0)


def tok():
    return "%032x" % rng.getrandbits(128)


def q(s):
    return '"' + s + '"'  # our strings need no escaping


def num_list(vals, ind):
    """A JSON array of numbers at indentation `ind` (the array's own key line is at ind - 2)."""
    pad = " " * ind
    return "[\n" + ",\n".join(pad + repr(v) for v in vals) + "\n" + " " * (ind - 2) + "]"


def record(fields):
    """One element of the top-level array, json.dump(indent=2) layout: `fields` is a list of (key, raw value)."""
    return "  {\n" + ",\n".join('    "%s": %s' % kv for kv in fields) + "\n  }"


class Table:
    def __init__(self, folder, name):
        self.f = open(os.path.join(folder, name + ".json"), "w", buffering=1 << 22)
        self.n = 0
        self.f.write("[\n")

    def add(self, text):
        if self.n:
            self.f.write(",\n")
        self.f.write(text)
        self.n += 1

    def close(self):
        self.f.write("\n]" if self.n else "]")
        self.f.close()


def quat_z(yaw, jitter=0.0):
    w, z = math.cos(yaw / 2), math.sin(yaw / 2)
    return [w, rng.uniform(-jitter, jitter), rng.uniform(-jitter, jitter), z]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="dataroot to write <out>/<version>/*.json into")
    ap.add_argument("--version", default="v1.0-trainval")
    ap.add_argument("--scenes", type=int, default=850)
    ap.add_argument("--samples", type=int, default=34149, help="total key frames (spread over the scenes)")
    ap.add_argument("--instances", type=int, default=64386)
    ap.add_argument("--annotations-per-instance", type=float, default=18.112, help="mean track length")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng.seed(a.seed)
    folder = os.path.join(a.out, a.version)
    os.makedirs(folder, exist_ok=True)
    t0 = time.time()

    sensor_tok = {c: tok() for c in CHANNELS}
    with open(os.path.join(folder, "sensor.json"), "w") as f:
        f.write("[\n" + ",\n".join(record([("token", q(sensor_tok[c])), ("channel", q(c)), (
            "modality", q("camera" if c.startswith("CAM") else "lidar" if c.startswith("LIDAR") else "radar"))])
            for c in CHANNELS) + "\n]")
    cat_tok = [tok() for _ in CATEGORIES]
    with open(os.path.join(folder, "category.json"), "w") as f:
        f.write("[\n" + ",\n".join(record([("token", q(t)), ("name", q(n)), ("description", q(n + " category.")),
                                           ("index", str(i))]) for i, (t, n) in enumerate(zip(cat_tok, CATEGORIES)))
                + "\n]")
    attr_tok = [tok() for _ in ATTRIBUTES]
    with open(os.path.join(folder, "attribute.json"), "w") as f:
        f.write("[\n" + ",\n".join(record([("token", q(t)), ("name", q(n)), ("description", q(n + "."))])
                                   for t, n in zip(attr_tok, ATTRIBUTES)) + "\n]")
    vis = [("1", "v0-40"), ("2", "v40-60"), ("3", "v60-80"), ("4", "v80-100")]
    with open(os.path.join(folder, "visibility.json"), "w") as f:
        f.write("[\n" + ",\n".join(record([("description", q("visibility of whole object is " + lvl)),
                                           ("token", q(t)), ("level", q(lvl))]) for t, lvl in vis) + "\n]")
    logs = []
    with open(os.path.join(folder, "log.json"), "w") as f:
        recs = []
        for i in range(68):
            t, loc = tok(), LOCATIONS[i % 4]
            name = "n%03d-2018-%02d-%02d-11-07-57+0800" % (8 + i % 8, 1 + i % 12, 1 + i % 28)
            logs.append((t, name))
            recs.append(record([("token", q(t)), ("logfile", q(name)), ("vehicle", q("n015")),
                                ("date_captured", q("2018-%02d-%02d" % (1 + i % 12, 1 + i % 28))),
                                ("location", q(loc))]))
        f.write("[\n" + ",\n".join(recs) + "\n]")

    T = {n: Table(folder, n) for n in ["scene", "sample", "sample_data", "ego_pose", "calibrated_sensor",
                                       "sample_annotation", "instance"]}
    base_ts = 1531885320000000
    for si in range(a.scenes):
        n_samp = a.samples // a.scenes + (1 if si < a.samples % a.scenes else 0)
        log_tok, log_name = logs[si % len(logs)]
        ts0 = base_ts + si * 30_000_000_000
        samp_tok = [tok() for _ in range(n_samp)]
        samp_ts = [ts0 + k * 500_000 + rng.randint(-2000, 2000) for k in range(n_samp)]
        scene_tok = tok()
        T["scene"].add(record([("token", q(scene_tok)), ("log_token", q(log_tok)), ("nbr_samples", str(n_samp)),
                               ("first_sample_token", q(samp_tok[0])), ("last_sample_token", q(samp_tok[-1])),
                               ("name", q("scene-%04d" % (si + 1))),
                               ("description", q("Synthetic benchmark scene, night, peds, parked cars"))]))
        for k in range(n_samp):
            T["sample"].add(record([("token", q(samp_tok[k])), ("timestamp", str(samp_ts[k])),
                                    ("prev", q(samp_tok[k - 1] if k else "")),
                                    ("next", q(samp_tok[k + 1] if k + 1 < n_samp else "")),
                                    ("scene_token", q(scene_tok))]))
        # ego path: a smooth curve in the map frame
        x0, y0, h0 = rng.uniform(300, 2000), rng.uniform(300, 2000), rng.uniform(-math.pi, math.pi)
        speed, turn = rng.uniform(0, 12), rng.uniform(-0.05, 0.05)

        def ego(ts):
            s = (ts - ts0) * 1e-6
            h = h0 + turn * s
            return [x0 + speed * s * math.cos(h), y0 + speed * s * math.sin(h), 0.0], quat_z(h, 0.003)

        # calibrated sensors of this scene
        cs_tok = {}
        for c in CHANNELS:
            cs_tok[c] = tok()
            if c in CAMS:
                yaw = math.radians(CAM_YAW[c])
                # camera looks along +z: rotate base (x right, y down, z forward) to the car frame, then by yaw
                qw, qz = math.cos(yaw / 2), math.sin(yaw / 2)
                b = [0.5, -0.5, 0.5, -0.5]
                rot = [qw * b[0] - qz * b[3], qw * b[1] - qz * b[2], qw * b[2] + qz * b[1], qw * b[3] + qz * b[0]]
                fx = rng.uniform(1250, 1270) if c != "CAM_BACK" else rng.uniform(800, 810)
                intr = "[\n" + ",\n".join("      " + num_list(row, 8) for row in [
                    [fx, 0.0, rng.uniform(800, 830)], [0.0, fx, rng.uniform(440, 500)], [0.0, 0.0, 1.0]]) + "\n    ]"
                trans = [rng.uniform(-1, 1.7), rng.uniform(-0.5, 0.5), rng.uniform(1.5, 1.6)]
            else:
                rot, intr = quat_z(rng.uniform(-math.pi, math.pi)), "[]"
                trans = [rng.uniform(0.9, 3.5), rng.uniform(-0.8, 0.8), rng.uniform(0.5, 1.9)]
            T["calibrated_sensor"].add(record([("token", q(cs_tok[c])), ("sensor_token", q(sensor_tok[c])),
                                               ("translation", num_list(trans, 6)), ("rotation", num_list(rot, 6)),
                                               ("camera_intrinsic", intr)]))
        # sample_data + ego_pose: per channel a linked list of key frames and sweeps
        for c in CHANNELS:
            chain = []  # (timestamp, sample index, key frame)
            for k in range(n_samp):
                chain.append((samp_ts[k] + rng.randint(0, 40000), k, True))
                if k + 1 < n_samp:
                    m = SWEEPS[c]
                    for j in range(m):
                        chain.append((samp_ts[k] + (j + 1) * 500_000 // (m + 1) + rng.randint(0, 9000), k + 1, False))
            toks = [tok() for _ in chain]
            cam = c in CAMS
            modality = "jpg" if cam else ("pcd" if c.startswith("RADAR") else "pcd")
            ext = ".jpg" if cam else (".pcd.bin" if c == "LIDAR_TOP" else ".pcd")
            hw = ("900", "1600") if cam else ("0", "0")
            for i, (ts, k, key) in enumerate(chain):
                fn = "%s/%s/%s__%s__%d%s" % ("samples" if key else "sweeps", c, log_name, c, ts, ext)
                T["sample_data"].add(record([
                    ("token", q(toks[i])), ("sample_token", q(samp_tok[k])), ("ego_pose_token", q(toks[i])),
                    ("calibrated_sensor_token", q(cs_tok[c])), ("timestamp", str(ts)), ("fileformat", q(modality)),
                    ("is_key_frame", "true" if key else "false"), ("height", hw[0]), ("width", hw[1]),
                    ("filename", q(fn)), ("prev", q(toks[i - 1] if i else "")),
                    ("next", q(toks[i + 1] if i + 1 < len(chain) else ""))]))
                tr, rot = ego(ts)
                T["ego_pose"].add(record([("token", q(toks[i])), ("timestamp", str(ts)),
                                          ("rotation", num_list(rot, 6)), ("translation", num_list(tr, 6))]))
        # instances and their annotation tracks
        n_inst = a.instances // a.scenes + (1 if si < a.instances % a.scenes else 0)
        for _ in range(n_inst):
            frac = a.annotations_per_instance - math.floor(a.annotations_per_instance)
            length = min(n_samp, int(a.annotations_per_instance) + (1 if rng.random() < frac else 0))
            start = rng.randint(0, n_samp - length)
            inst_tok, ann_tok = tok(), [tok() for _ in range(length)]
            cat = rng.randrange(len(CATEGORIES))
            T["instance"].add(record([("token", q(inst_tok)), ("category_token", q(cat_tok[cat])),
                                      ("nbr_annotations", str(length)), ("first_annotation_token", q(ann_tok[0])),
                                      ("last_annotation_token", q(ann_tok[-1]))]))
            cx, cy = x0 + rng.uniform(-60, 60), y0 + rng.uniform(-60, 60)
            size = [round(rng.uniform(0.5, 3), 3), round(rng.uniform(0.5, 12), 3), round(rng.uniform(1, 4), 3)]
            for j in range(length):
                k = start + j
                T["sample_annotation"].add(record([
                    ("token", q(ann_tok[j])), ("sample_token", q(samp_tok[k])), ("instance_token", q(inst_tok)),
                    ("visibility_token", q(str(rng.randint(1, 4)))),
                    ("attribute_tokens", "[\n      %s\n    ]" % q(attr_tok[rng.randrange(8)])),
                    ("translation", num_list([round(cx + 0.4 * j, 3), round(cy, 3), round(rng.uniform(0, 2), 3)], 6)),
                    ("size", num_list(size, 6)), ("rotation", num_list(quat_z(rng.uniform(-3, 3)), 6)),
                    ("prev", q(ann_tok[j - 1] if j else "")), ("next", q(ann_tok[j + 1] if j + 1 < length else "")),
                    ("num_lidar_pts", str(rng.randint(0, 400))), ("num_radar_pts", str(rng.randint(0, 8)))]))
        if (si + 1) % 50 == 0:
            print("scene %d/%d, %.0f s" % (si + 1, a.scenes, time.time() - t0), file=sys.stderr, flush=True)
    for t in T.values():
        t.close()
    sizes = {n: os.path.getsize(os.path.join(folder, n + ".json")) for n in T}
    print("wrote %s in %.0f s: %s" % (folder, time.time() - t0,
                                      ", ".join("%s %d records %.0f MB" % (n, T[n].n, sizes[n] / 1e6) for n in T)))


if __name__ == "__main__":
    main()
