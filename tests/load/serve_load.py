#!/usr/bin/env python3
"""Load benchmark of `kinetrace serve` (a script, not a test).

Starts the real service on a loopback port with a temporary data folder, submits a job that
renders on every core, and while it renders runs CLIENTS concurrent clients polling the
job's status (GET /v1/jobs/{id}, keep-alive) and FOLLOWERS clients following its events
(SSE), for SECONDS seconds. Prints requests per second, p50/p99/max latency, errors, the
events received and the load average, as one JSON line at the end.

    python3 tests/load/serve_load.py [--binary target/release/kinetrace] [--clients 200]
                                      [--followers 20] [--seconds 30] [--frames 100]
                                      [--conditional] [--size 640x480] [--spp 32]
                                      [--processes 1] [--interval 0]

--frames sets the length of the rendering job (the job view stays small whatever it is; the
frames are paged). --interval S paces each poller to one request every S seconds (0, the
default, is a closed loop: each poller sends its next request as soon as the last one is
answered, so it measures the service at saturation). A paced run is the realistic one (a
dashboard or a CI script polls at a rate): its latency is measured from the moment the request
was due, not from when it was sent, so a stalled server cannot hide its stall by delaying the
clients (no coordinated omission). --conditional makes the pollers send If-None-Match with the last ETag,
as a well-behaved client does (304 answers count as successes).

Standard library only (asyncio streams). The clients run in one process by default; with 200
clients one Python thread is the client's limit (closed loop: latency is about clients over
throughput), so --processes N spreads them over N processes.
"""

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def multipart(parts):
    boundary = "load-" + uuid.uuid4().hex
    body = b""
    for name, data in parts:
        body += (f"--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{name}\"\r\n\r\n").encode()
        body += data + b"\r\n"
    body += f"--{boundary}--\r\n".encode()
    return f"multipart/form-data; boundary={boundary}", body


async def request(reader, writer, host, method, path, body=b"", content_type=None, headers=None, meta=None):
    head = f"{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: keep-alive\r\n"
    for k, v in (headers or {}).items():
        head += f"{k}: {v}\r\n"
    if content_type:
        head += f"Content-Type: {content_type}\r\n"
    head += f"Content-Length: {len(body)}\r\n\r\n"
    writer.write(head.encode() + body)
    await writer.drain()
    status_line = await reader.readline()
    if not status_line:
        raise ConnectionError("connection closed")
    status = int(status_line.split()[1])
    length = 0
    while True:
        line = await reader.readline()
        if line in (b"\r\n", b"\n", b""):
            break
        k, _, v = line.decode().partition(":")
        if k.lower() == "content-length":
            length = int(v.strip())
        if meta is not None:
            meta[k.lower()] = v.strip()
    data = await reader.readexactly(length) if length else b""
    return status, data


async def poller(host, port, path, stop_at, latencies, errors, statuses, conditional, interval, phase):
    reader, writer = await asyncio.open_connection(host, port)
    etag = None
    due = time.perf_counter() + phase * interval  # pollers start spread over one interval
    while time.monotonic() < stop_at:
        if interval > 0:
            wait = due - time.perf_counter()
            if wait > 0:
                await asyncio.sleep(wait)
            t0 = due  # latency counts from when the request was due
            due += interval
        else:
            t0 = time.perf_counter()
        try:
            meta = {}
            headers = {"If-None-Match": etag} if (conditional and etag) else None
            status, _ = await request(reader, writer, f"{host}:{port}", "GET", path, headers=headers, meta=meta)
            statuses[status] = statuses.get(status, 0) + 1
            if status == 200:
                etag = meta.get("etag")
            elif status != 304:
                errors.append(f"status {status}")
        except Exception as e:  # a refused or dropped connection is an error
            errors.append(repr(e))
            reader, writer = await asyncio.open_connection(host, port)
            continue
        latencies.append(time.perf_counter() - t0)
    writer.close()


async def follower(host, port, path, stop_at, counts, errors):
    reader, writer = await asyncio.open_connection(host, port)
    writer.write(f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nAccept: text/event-stream\r\n\r\n".encode())
    await writer.drain()
    status = int((await reader.readline()).split()[1])
    if status != 200:
        errors.append(f"events status {status}")
        return
    n = 0
    while time.monotonic() < stop_at:
        try:
            line = await asyncio.wait_for(reader.readline(), timeout=max(0.1, stop_at - time.monotonic()))
        except asyncio.TimeoutError:
            break
        if not line:
            errors.append("event stream closed early")
            break
        if line.startswith(b"event:"):
            n += 1
    counts.append(n)
    writer.close()


async def main_async(clients, followers, seconds, conditional, interval, host, port, job_id):
    stop_at = time.monotonic() + seconds
    latencies, errors, counts, statuses = [], [], [], {}
    tasks = [poller(host, port, f"/v1/jobs/{job_id}", stop_at, latencies, errors, statuses, conditional,
                    interval, i / max(1, clients))
             for i in range(clients)]
    tasks += [follower(host, port, f"/v1/jobs/{job_id}/events", stop_at, counts, errors) for _ in range(followers)]
    t0 = time.monotonic()
    await asyncio.gather(*tasks)
    return latencies, errors, counts, statuses, time.monotonic() - t0


def client_share(share):
    """One client process's part of the load (run in a child process)."""
    return asyncio.run(main_async(*share))


def run_clients(args, host, port, job_id):
    """The clients, in --processes processes (one Python thread is the client's limit)."""
    n = max(1, args.processes)
    shares = [(args.clients // n + (i < args.clients % n), args.followers // n + (i < args.followers % n),
               args.seconds, args.conditional, args.interval, host, port, job_id) for i in range(n)]
    if n == 1:
        return client_share(shares[0])
    import multiprocessing
    with multiprocessing.get_context("fork").Pool(n) as pool:
        parts = pool.map(client_share, shares)
    latencies, errors, counts, statuses = [], [], [], {}
    for lat, err, cnt, st, _ in parts:
        latencies += lat
        errors += err
        counts += cnt
        for k, v in st.items():
            statuses[k] = statuses.get(k, 0) + v
    return latencies, errors, counts, statuses, max(p[4] for p in parts)


def http_json(host, port, method, path, body=b"", content_type=None):
    async def go():
        r, w = await asyncio.open_connection(host, port)
        s, d = await request(r, w, f"{host}:{port}", method, path, body, content_type)
        w.close()
        return s, json.loads(d) if d else None
    # The script's own requests come from the pollers' address: wait out the rate limit.
    for _ in range(50):
        s, d = asyncio.run(go())
        if s != 429:
            return s, d
        time.sleep(0.2)
    return s, d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=os.path.join(ROOT, "target/release/kinetrace"))
    ap.add_argument("--clients", type=int, default=200)
    ap.add_argument("--followers", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=30)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--conditional", action="store_true")
    ap.add_argument("--interval", type=float, default=0.0,
                    help="seconds between one poller's requests (0: closed loop, as fast as answered)")
    ap.add_argument("--processes", type=int, default=1, help="client processes sharing the clients")
    ap.add_argument("--size", default="640x480", help="frame size of the rendering job, WxH")
    ap.add_argument("--server-arg", action="append", default=[],
                    help="a flag for `kinetrace serve` (repeatable), e.g. --server-arg=--rate-limit=0")
    ap.add_argument("--spp", type=int, default=32, help="samples per pixel of the rendering job (small: frames finish often, so the job view changes often)")
    args = ap.parse_args()

    data = tempfile.mkdtemp(prefix="kinetrace-load-")
    server = subprocess.Popen([args.binary, "serve", "--addr", "127.0.0.1:0", "--data", data, *args.server_arg],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=dict(os.environ, KINETRACE_LOG="warn"))
    line = server.stdout.readline().decode().strip()
    url = line.rsplit(" ", 1)[-1]
    host, port = url.removeprefix("http://").split(":")
    port = int(port)
    try:
        example = os.path.join(ROOT, "examples/leg_walk")
        job = json.load(open(os.path.join(example, "leg_walk.job.json")))
        job["frames"] = f"1-{args.frames}"  # more than the run lasts: every core renders throughout
        w, h = (int(v) for v in args.size.split("x"))
        job["render"].update(width=w, height=h, spp=args.spp)
        parts = [("job", json.dumps(job).encode())]
        for f in ["leg.rig.json", "walk.clip.json"]:
            parts.append((f, open(os.path.join(example, f), "rb").read()))
        ct, body = multipart(parts)
        s, created = http_json(host, port, "POST", "/v1/jobs", body, ct)
        assert s == 201, (s, created)
        job_id = created["id"]
        while http_json(host, port, "GET", f"/v1/jobs/{job_id}")[1]["state"] != "running":
            time.sleep(0.1)
        load_before = os.getloadavg()
        latencies, errors, counts, statuses, elapsed = run_clients(args, host, port, job_id)
        load_after = os.getloadavg()
        _, j = http_json(host, port, "GET", f"/v1/jobs/{job_id}")
        latencies.sort()
        q = lambda p: latencies[min(len(latencies) - 1, int(p * len(latencies)))] * 1000 if latencies else None
        result = {
            "binary": os.path.relpath(args.binary, ROOT), "job_frames": args.frames, "conditional": args.conditional,
            "frame_size": args.size, "spp": args.spp, "client_processes": args.processes,
            "mode": f"paced, one request per poller every {args.interval} s" if args.interval > 0 else "closed loop",
            "clients": args.clients, "followers": args.followers, "seconds": round(elapsed, 1),
            "statuses": {str(k): v for k, v in sorted(statuses.items())},
            "requests": len(latencies), "requests_per_s": round(len(latencies) / elapsed, 1),
            "p50_ms": q(0.50) and round(q(0.50), 2), "p99_ms": q(0.99) and round(q(0.99), 2),
            "max_ms": latencies and round(latencies[-1] * 1000, 2), "server_args": args.server_arg,
            "errors": len(errors), "error_kinds": sorted(set(errors))[:5],
            "events_per_follower": [min(counts), max(counts)] if counts else None,
            "frames_rendered_meanwhile": j["frames"]["done"], "job_state": j["state"],
            "cpus": os.cpu_count(), "loadavg_before": load_before, "loadavg_after": load_after,
        }
        http_json(host, port, "POST", f"/v1/jobs/{job_id}/cancel", b"{}", "application/json")
        print(json.dumps(result))
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
        subprocess.run(["rm", "-rf", data])


if __name__ == "__main__":
    sys.exit(main())
