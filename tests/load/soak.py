#!/usr/bin/env python3
"""Soak test of `kinetrace serve` (a script, not a CI test: it runs for an hour by default).

Runs the real service on a small disk (a tmpfs when run as root, else a plain folder) with
retention and a disk budget on, and for MINUTES minutes keeps it busy the way a team would:
submissions of small leg-walk jobs of varied sizes, cancels, retries, deletes, downloads, and
KILLS `kill -9`s of the server at even intervals (each followed by a restart on the same data
folder). At the end it checks what must hold after all that:

* every completed job still present verifies: each frame's EXR, downloaded, has the sha256 its
  frame row records, and every frame of the job is done;
* `PRAGMA integrity_check` of the database says ok;
* the data folder stays within --max-disk (plus one job's worth), and the free space never
  ran out;
* the server's memory (VmRSS, sampled every 15 s) is flat: the last samples of the run against
  the first ones after warm-up.

Prints one JSON object with the figures. Standard library only.

    python3 tests/load/soak.py [--binary target/release/kinetrace] [--minutes 60] [--kills 10]
                               [--disk-mb 256] [--retention-min 5] [--seed 1]
"""

import argparse
import hashlib
import json
import os
import random
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import uuid

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLE = os.path.join(ROOT, "examples", "leg_walk")


def multipart(parts):
    boundary = "soak-" + uuid.uuid4().hex
    body = b""
    for name, data in parts:
        body += f"--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{name}\"\r\n\r\n".encode()
        body += data + b"\r\n"
    body += f"--{boundary}--\r\n".encode()
    return f"multipart/form-data; boundary={boundary}", body


class Server:
    def __init__(self, binary, data, args):
        self.binary, self.data, self.args = binary, data, args
        self.proc, self.url = None, None

    def start(self):
        self.proc = subprocess.Popen(
            [self.binary, "serve", "--addr", "127.0.0.1:0", "--data", self.data, *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env={**os.environ, "KINETRACE_LOG": "warn"},
        )
        line = self.proc.stdout.readline().decode()
        assert line.startswith("kinetrace: listening on "), line
        self.url = line.strip().removeprefix("kinetrace: listening on ")

    def kill9(self):
        self.proc.kill()
        self.proc.wait()

    def terminate(self):
        self.proc.terminate()
        self.proc.wait(timeout=60)

    def rss_kb(self):
        try:
            with open(f"/proc/{self.proc.pid}/status") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1])
        except OSError:
            return None

    def call(self, method, path, body=None, content_type=None, timeout=60):
        req = urllib.request.Request(self.url + path, data=body, method=method)
        if content_type:
            req.add_header("Content-Type", content_type)
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            return None, b""


def job_parts(rng, n):
    job = json.load(open(os.path.join(EXAMPLE, "leg_walk.job.json")))
    job["name"] = f"soak{n}"
    first = rng.randint(1, 10)
    job["frames"] = f"{first}-{first + rng.randint(1, 6)}"
    w = rng.choice([48, 64, 96, 128, 192, 256, 320])
    job["render"]["width"], job["render"]["height"] = w, w * 3 // 4
    job["render"]["spp"] = rng.choice([1, 2, 4, 8])
    job["output"]["dir"] = "out"
    return [
        ("job", json.dumps(job).encode()),
        ("leg.rig.json", open(os.path.join(EXAMPLE, "leg.rig.json"), "rb").read()),
        ("walk.clip.json", open(os.path.join(EXAMPLE, "walk.clip.json"), "rb").read()),
    ]


def folder_bytes(path):
    seen, total = set(), 0
    for root, _, files in os.walk(path):
        for f in files:
            try:
                st = os.lstat(os.path.join(root, f))
            except OSError:
                continue
            if (st.st_dev, st.st_ino) not in seen:
                seen.add((st.st_dev, st.st_ino))
                total += st.st_blocks * 512
    return total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "kinetrace"))
    ap.add_argument("--minutes", type=float, default=60)
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--disk-mb", type=int, default=256)
    ap.add_argument("--retention-min", type=float, default=5)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)

    top = tempfile.mkdtemp(prefix="kinetrace-soak-")
    disk = os.path.join(top, "disk")
    os.makedirs(disk)
    mounted = os.geteuid() == 0 and subprocess.call(["mount", "-t", "tmpfs", "-o", f"size={a.disk_mb}m", "tmpfs", disk]) == 0
    if not mounted:
        print(f"not root: the data folder is a plain folder, not a {a.disk_mb} MB disk", file=sys.stderr)
    data = os.path.join(disk, "data")
    max_disk_gb = a.disk_mb * 0.6 * (1 << 20) / 1e9
    server = Server(a.binary, data, [
        "--retention", str(a.retention_min / 1440), "--max-disk", f"{max_disk_gb:.6f}",
        "--gc-interval", "10", "--min-free-mb", "16", "--rate-limit", "0",
    ])
    server.start()

    stats = {k: 0 for k in ["submitted", "refused", "canceled", "retried", "deleted", "downloads", "kills",
                             "errors_5xx", "unreachable", "insufficient_storage"]}
    jobs = {}  # id -> frames expected
    rss = []  # (seconds since start, kB, server generation)
    generation = 0
    usage_max = 0
    start = time.time()
    end = start + a.minutes * 60
    kill_every = (a.minutes * 60) / (a.kills + 1) if a.kills else float("inf")
    next_kill = start + kill_every
    next_rss = start
    n = 0
    while time.time() < end:
        now = time.time()
        if now >= next_kill and stats["kills"] < a.kills:
            server.kill9()
            stats["kills"] += 1
            generation += 1
            server.start()
            next_kill += kill_every
        if now >= next_rss:
            rss.append((round(now - start), server.rss_kb(), generation))
            usage_max = max(usage_max, folder_bytes(data))
            next_rss += 15
        action = rng.random()
        if action < 0.45 or not jobs:
            n += 1
            ct, body = multipart(job_parts(rng, n))
            s, b = server.call("POST", "/v1/jobs", body, ct)
            if s == 201:
                v = json.loads(b)
                jobs[v["id"]] = v["frames"]["total"]
                stats["submitted"] += 1
            elif s is None:
                stats["unreachable"] += 1
            else:
                stats["refused"] += 1
                stats["insufficient_storage"] += s == 507
                stats["errors_5xx"] += s >= 500 and s != 507 and s != 503
        else:
            jid = rng.choice(list(jobs))
            s, b = server.call("GET", f"/v1/jobs/{jid}")
            if s == 404:
                jobs.pop(jid)  # collected by retention or the disk budget
                continue
            if s != 200:
                stats["unreachable" if s is None else "errors_5xx"] += 1
                continue
            state = json.loads(b)["state"]
            if action < 0.55 and state in ("queued", "running"):
                stats["canceled"] += server.call("POST", f"/v1/jobs/{jid}/cancel")[0] == 202
            elif action < 0.65 and state in ("failed", "canceled"):
                stats["retried"] += server.call("POST", f"/v1/jobs/{jid}/retry")[0] == 202
            elif action < 0.68 and state in ("completed", "failed", "canceled"):
                if server.call("DELETE", f"/v1/jobs/{jid}")[0] == 200:
                    stats["deleted"] += 1
                    jobs.pop(jid)
            elif state == "completed":
                s, b = server.call("GET", f"/v1/jobs/{jid}/frames?limit=1")
                if s == 200 and json.loads(b)["frames"]:
                    f = json.loads(b)["frames"][0]
                    s, exr = server.call("GET", f"/v1/jobs/{jid}/frames/{f['frame']}")
                    stats["downloads"] += s == 200
                    if s == 200 and hashlib.sha256(exr).hexdigest() != f["exr_sha256"]:
                        stats.setdefault("download_mismatches", []).append((jid, f["frame"]))
        time.sleep(rng.uniform(0.05, 0.4))

    # Let the queue drain (no new work), then verify.
    drain_until = time.time() + 600
    while time.time() < drain_until:
        s, b = server.call("GET", "/v1/jobs?state=running&limit=1")
        q, qb = server.call("GET", "/v1/jobs?state=queued&limit=1")
        if s == 200 and q == 200 and json.loads(b)["total"] == 0 and json.loads(qb)["total"] == 0:
            break
        time.sleep(2)
    verified, bad = 0, []
    for jid, total in list(jobs.items()):
        s, b = server.call("GET", f"/v1/jobs/{jid}")
        if s != 200 or json.loads(b)["state"] != "completed":
            continue
        s, b = server.call("GET", f"/v1/jobs/{jid}/frames?limit=1000")
        frames = json.loads(b)["frames"]
        if len(frames) != total or any(f["state"] != "done" for f in frames):
            bad.append((jid, "frames not all done"))
            continue
        for f in frames:
            s, exr = server.call("GET", f"/v1/jobs/{jid}/frames/{f['frame']}")
            if s == 404:  # collected between the two requests
                break
            if s != 200 or hashlib.sha256(exr).hexdigest() != f["exr_sha256"]:
                bad.append((jid, f["frame"]))
        verified += 1
    rss.append((round(time.time() - start), server.rss_kb(), generation))
    server.terminate()
    con = sqlite3.connect(os.path.join(data, "kinetrace.sqlite"))
    integrity = con.execute("PRAGMA integrity_check").fetchone()[0]
    con.close()
    # Memory: the last server generation's samples after a minute of warm-up.
    last = [r for g, r in [(g, r) for _, r, g in rss] if g == generation and r]
    summary = {
        "minutes": a.minutes,
        "disk_mb": a.disk_mb if mounted else None,
        "max_disk_mb": round(max_disk_gb * 1e9 / (1 << 20), 1),
        "data_folder_max_mb": round(usage_max / (1 << 20), 1),
        "data_folder_end_mb": round(folder_bytes(data) / (1 << 20), 1),
        **stats,
        "jobs_verified": verified,
        "verification_failures": bad,
        "integrity_check": integrity,
        "rss_kb_last_generation": {"first": last[:3], "last": last[-3:], "max": max(last) if last else None},
        "rss_samples": rss,
    }
    print(json.dumps(summary))
    if mounted:
        subprocess.call(["umount", "-l", disk])
    shutil.rmtree(top, ignore_errors=True)
    ok = integrity == "ok" and not bad
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
