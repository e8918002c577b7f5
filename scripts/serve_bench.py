#!/usr/bin/env python3
"""Memory and latency of `vecset serve` over a run of edit jobs (docs/api.md, docs/benchmarks.md).

Usage: python3 scripts/serve_bench.py BUILD/vecset MODEL_DIR [--jobs 20] [--json OUT]

Starts the server on a free port of 127.0.0.1 with a fresh data folder, uploads the snowman demo,
a mask over its top fifth and that view painted white there (the hat removal), and runs --jobs
edits one after the other (seeds 1..N) while a client polls GET /jobs/{id}. Prints and writes the
server's resident memory after start-up, after the first job and after the last, the seconds per
job, and the polling latency (median, 99th percentile).
"""
import argparse
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def png(width, height, rows):
    """An 8-bit greyscale or RGB PNG from rows of bytes (channels from the row length)."""
    channels = len(rows[0]) // width
    colour = {1: 0, 3: 2}[channels]
    raw = b"".join(b"\0" + bytes(r) for r in rows)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) +
            chunk(b"IEND", b""))


def request(url, data=None, method=None, headers=None):
    req = urllib.request.Request(url, data=data, method=method, headers=headers or {})
    with urllib.request.urlopen(req, timeout=600) as r:
        return r.read()


def upload(base, name, content):
    boundary = "vecsetbench"
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{name}\"\r\n"
            "Content-Type: application/octet-stream\r\n\r\n").encode() + content + \
        f"\r\n--{boundary}--\r\n".encode()
    out = request(base + "api/v1/assets", body, "POST",
                  {"Content-Type": f"multipart/form-data; boundary={boundary}"})
    return json.loads(out)["id"]


def post_json(base, path, obj):
    return request(base + path, json.dumps(obj).encode(), "POST", {"Content-Type": "application/json"})


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("model")
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json")
    a = ap.parse_args()
    data = tempfile.mkdtemp(prefix="vecset-serve-bench.")
    port = free_port()
    base = f"http://127.0.0.1:{port}/"
    server = subprocess.Popen([a.binary, "--threads", str(a.threads), "serve", "--model", a.model,
                               "--port", str(port), "--data", data],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(600):
            try:
                request(base + "api/v1/health")
                break
            except OSError:
                time.sleep(0.2)
        rss = lambda: json.loads(request(base + "api/v1/health"))["memory"]["rss_bytes"]
        mesh = upload(base, "snowman.glb", open(os.path.join(ROOT, "web/demos/snowman.glb"), "rb").read())
        n = a.size
        sil = request(base + "api/v1/render", json.dumps({"mesh": mesh, "size": n, "pass": "mask"}).encode(),
                      "POST", {"Content-Type": "application/json"})
        # The silhouette's rows from the PNG the server sent (8-bit, filter bytes per row).
        view_png = post_json(base, "api/v1/render", {"mesh": mesh, "size": n})
        rows_sil = decode_png_rows(sil)
        top = min(y for y, r in enumerate(rows_sil) if max(r) > 127)
        bottom = max(y for y, r in enumerate(rows_sil) if max(r) > 127)
        cut = top + (bottom - top) // 5
        view_rows = decode_png_rows(view_png)
        mask_rows, edited_rows = [], []
        for y in range(n):
            hit = max(0, top - 4) <= y <= cut
            mask_rows.append([255 if hit else 0] * n)
            edited_rows.append([255] * (3 * n) if hit else list(view_rows[y]))
        mask = upload(base, "mask.png", png(n, n, mask_rows))
        edited = upload(base, "edited.png", png(n, n, edited_rows))
        rss_start = rss()
        seconds, rss_after, latency = [], [], []
        for k in range(a.jobs):
            job = json.loads(post_json(base, "api/v1/jobs", {
                "kind": "edit", "inputs": {"mesh": mesh, "edited_view": edited, "mask": mask},
                "params": {"seed": k + 1, "diagnostics": False}}))
            t0 = time.time()
            while True:
                t = time.time()
                state = json.loads(request(base + "api/v1/jobs/" + job["id"]))
                latency.append((time.time() - t) * 1000)
                if state["state"] in ("done", "failed", "cancelled"):
                    break
                time.sleep(0.05)
            if state["state"] != "done":
                sys.exit(f"job {job['id']} {state['state']}: {state['error']}")
            seconds.append(time.time() - t0)
            rss_after.append(rss())
            print(f"job {k + 1}/{a.jobs}: {seconds[-1]:.1f} s, rss {rss_after[-1] / 2**20:.0f} MiB", flush=True)
        latency.sort()
        out = {"jobs": a.jobs, "threads": a.threads, "view_size": n,
               "rss_mib_after_start": rss_start / 2**20, "rss_mib_after_first_job": rss_after[0] / 2**20,
               "rss_mib_after_last_job": rss_after[-1] / 2**20,
               "seconds_per_job_median": sorted(seconds)[len(seconds) // 2],
               "status_ms_median": latency[len(latency) // 2],
               "status_ms_p99": latency[min(len(latency) - 1, len(latency) * 99 // 100)],
               "status_requests": len(latency)}
        print(json.dumps(out, indent=2))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(out, f, indent=2)
    finally:
        server.terminate()
        server.wait(timeout=60)
        shutil.rmtree(data, ignore_errors=True)


def decode_png_rows(data):
    """Rows of an 8-bit non-interlaced PNG as lists of bytes (the filters undone)."""
    pos, idat, width, height, channels = 8, b"", 0, 0, 0
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, _, colour = struct.unpack(">IIBB", body[:10])
            channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], [0] * stride
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = list(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line[::channels] if channels != 3 else line)
        prev = line
    return rows


if __name__ == "__main__":
    main()
