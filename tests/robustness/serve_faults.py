#!/usr/bin/env python3
"""Faults around `vecset serve`: a server killed during a job, clients that go away, a flood of
bad requests.

    serve_faults.py VECSET MODEL_DIR [--kills N] [--seed S] [--flood N] [--flood-seconds T]
                    [--budget S] [--checks 1234]

Every server listens on 127.0.0.1 on a free port (--port 0), in a data folder of its own under a
temporary folder; all are killed and the folder removed at the end.

1. Killed during a job: a `generate` job (10 steps on the bundled model) is SIGKILLed at seeded
   random moments of its run (one moment in each part of the run measured uninterrupted, after
   the job is seen running with a step done), and the server is started again on the same data
   folder (the last kill once the decode's last step is seen, as the result is written). Then
   the killed job is "failed" with "the server stopped while the job ran" (or "done"
   when it ended before the kill), every file any job lists can be fetched and is whole (GLB
   magic and length field, JSON parses, PNG ends with IEND) and equals the file on disk, no listed
   name has .tmp or .part in it, every file of the job folders under a final name is whole, and
   the job submitted after the restart runs (the last one to "done").
2. A client goes away mid-upload (raw socket: POST /api/v1/assets declaring 2 MB, part of it
   sent, closed), 20 times: the server still answers /health, and <data>/assets holds what it held
   before (no asset, no staged `incoming-` file).
3. A client goes away mid event stream (GET /jobs/{id}/events of the running job, a few bytes
   read, or none, closed), several times and once as a burst of more streams than the server has
   HTTP threads: /health still answers (its latency is printed). A full stream still ends with
   `event: done`, and the job ends "done". Then 40 streams are held open on a long job (1000
   steps, cancelled afterwards): each of the 40 connects in under 0.9 s (the listen queue has
   room for them all, so no SYN is dropped and retried), at most half the HTTP threads (16)
   stream and the rest get 503, and /health answers within 2 s while they are held.
4. A flood of bad requests (malformed and 64 KB JSON bodies, unknown kinds, bad ids, '..' paths,
   wrong content types, bodies over --max-upload-mb, truncated multipart, garbage request lines):
   each gets its expected 4xx (or, for garbage, a 4xx or a closed connection). The server's VmRSS
   is read after a warm-up (every kind of request from 32 clients at once, so that each of the
   server's 32 HTTP threads, and the allocator arena it uses, has held the large bodies; then 200
   requests, then passes of 500 until a pass adds less than 2 MiB) and after 3000 more (60 s at
   most): it must grow less than 20 MiB (a 64 KB body kept per large request would be 60 MiB).
   When it grew more, a second flood of as many requests follows, and it must grow less than
   20 MiB over that one: a leak grows by the same amount each time, an allocator that takes
   memory once does not. Its open files must grow less than 16. Then a chunked body over
   --max-upload-mb is refused with 411 before it is read (the HTTP layer limits bodies by their
   Content-Length only), and a negative Content-Length with 400 at once.

Checks 3 and 1 share one data folder (3 runs on its first job, whose time paces the kills), 2
runs on the same server afterwards, 4 on a server of its own with --max-upload-mb 0.25.

Exit 0 when all holds, 1 otherwise (each failure named), 77 when it cannot run here.
"""
import argparse
import http.client
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

from checks import cut_short, fail, failures

SKIP = 77
HOST = "127.0.0.1"
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RSS_GROWTH_BOUND_MB = 20.0  # MiB; a 64 KB body kept per large-body request (~940 of 3000): 60
HTTP_THREADS = 32  # vecset serve's (ServeOptions::http_threads)
FD_GROWTH_BOUND = 16
STOPPED_MESSAGE = "the server stopped while the job ran"

T0 = time.monotonic()


def check(cond, what):
    if not cond:
        fail(what)
    return cond


def say(*args):
    print("[%5.1f s]" % (time.monotonic() - T0), *args, flush=True)


class CannotRun(Exception):
    pass


def whole(name, data):
    return cut_short(name, data)


# --- HTTP over a raw socket (for what http.client will not send) -------------------------------

def exchange(port, data, timeout=30.0):
    """Sends `data` on a new connection; returns (status, body) of the first response, or
    (None, b"") when the server closed the connection without one."""
    s = socket.create_connection((HOST, port), timeout=timeout)
    try:
        try:
            s.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server may answer (and close) before it has read all of it
        buf = b""
        while b"\r\n\r\n" not in buf:
            try:
                b = s.recv(65536)
            except ConnectionResetError:
                b = b""
            if not b:
                return (None, b"") if not buf else (_status(buf), b"")
            buf += b
        head, body = buf.split(b"\r\n\r\n", 1)
        length = None
        for line in head.split(b"\r\n")[1:]:
            k, _, v = line.partition(b":")
            if k.strip().lower() == b"content-length":
                length = int(v.strip())
        while length is not None and len(body) < length:
            try:
                b = s.recv(65536)
            except ConnectionResetError:
                b = b""
            if not b:
                break
            body += b
        return _status(head), body
    finally:
        s.close()


def _status(head):
    try:
        return int(head.split(b"\r\n", 1)[0].split(b" ")[1])
    except (IndexError, ValueError):
        return -1


def request_bytes(method, path, body=b"", ctype=None, extra=()):
    lines = ["%s %s HTTP/1.1" % (method, path), "Host: %s" % HOST, "Connection: close"]
    if ctype:
        lines.append("Content-Type: " + ctype)
    if body or method in ("POST", "PUT"):
        lines.append("Content-Length: %d" % len(body))
    lines.extend(extra)
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


def multipart(field, filename, content, boundary="vecsetFaultBoundary7"):
    body = (("--%s\r\nContent-Disposition: form-data; name=\"%s\"; filename=\"%s\"\r\n"
             "Content-Type: application/octet-stream\r\n\r\n") % (boundary, field, filename)
            ).encode() + content + ("\r\n--%s--\r\n" % boundary).encode()
    return body, "multipart/form-data; boundary=" + boundary


# --- one server process -------------------------------------------------------------------------

class Server:
    def __init__(self, vecset, model, data, logs, extra=()):
        self.vecset, self.model, self.data, self.logs, self.extra = vecset, model, data, logs, extra
        self.proc = None
        self.port = None
        self.starts = 0

    def start(self, timeout=120.0):
        self.starts += 1
        tag = "%s-%d" % (os.path.basename(self.data), self.starts)
        self.out_path = os.path.join(self.logs, tag + ".out")
        self.err_path = os.path.join(self.logs, tag + ".err")
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.proc = subprocess.Popen(
                [self.vecset, "--threads", "1", "serve", "--model", self.model, "--host", HOST,
                 "--port", "0", "--data", self.data, "--web", os.path.join(REPO, "web")] +
                list(self.extra), stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                start_new_session=True)
        t = time.monotonic()
        while time.monotonic() - t < timeout:
            with open(self.out_path, "rb") as f:
                text = f.read().decode("utf-8", "replace")
            marker = "http://%s:" % HOST
            if marker in text and "/" in text.split(marker, 1)[1]:
                self.port = int(text.split(marker, 1)[1].split("/", 1)[0])
                return self
            if self.proc.poll() is not None:
                err = self.stderr_tail()
                if "cannot listen" in err:
                    raise CannotRun("vecset serve cannot listen on %s: %s" % (HOST, err))
                raise RuntimeError("vecset serve exited %d at start-up: %s" %
                                   (self.proc.returncode, err))
            time.sleep(0.05)
        raise RuntimeError("vecset serve printed no URL within %.0f s: %s" %
                           (timeout, self.stderr_tail()))

    def stderr_tail(self, n=1500):
        try:
            with open(self.err_path, "rb") as f:
                return f.read().decode("utf-8", "replace")[-n:]
        except OSError:
            return ""

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def kill(self):
        if self.proc is not None and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
        if self.proc is not None:
            self.proc.wait()

    def stop(self):
        if self.proc is None or self.proc.poll() is not None:
            return
        os.kill(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            fail("vecset serve (%s) did not stop within 20 s of SIGTERM" % self.data)
            self.kill()

    def proc_status(self, key):
        """A field of /proc/<pid>/status, the number part (VmRSS in kB, Threads)."""
        with open("/proc/%d/status" % self.proc.pid) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
        raise CannotRun("no %s in /proc/%d/status" % (key, self.proc.pid))

    def open_files(self):
        return len(os.listdir("/proc/%d/fd" % self.proc.pid))

    def call(self, method, path, body=None, headers=None, timeout=60.0):
        """(status, headers dict, bytes)."""
        c = http.client.HTTPConnection(HOST, self.port, timeout=timeout)
        try:
            if isinstance(body, (dict, list)):
                body = json.dumps(body).encode()
                headers = dict(headers or {}, **{"Content-Type": "application/json"})
            c.request(method, path, body=body, headers=headers or {})
            r = c.getresponse()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
        finally:
            c.close()

    def json(self, method, path, body=None, expect=(200,)):
        status, _, data = self.call(method, path, body)
        if status not in expect:
            raise RuntimeError("%s %s: HTTP %d (expected %s): %s" %
                               (method, path, status, expect, data[:400]))
        return json.loads(data)

    def upload(self, filename, content):
        body, ctype = multipart("file", filename, content)
        status, _, data = self.call("POST", "/api/v1/assets", body, {"Content-Type": ctype})
        if status not in (200, 201):
            raise RuntimeError("uploading %s: HTTP %d: %s" % (filename, status, data[:400]))
        return json.loads(data)["id"]

    def job(self, jid):
        return self.json("GET", "/api/v1/jobs/" + jid)

    def submit(self, request):
        return self.json("POST", "/api/v1/jobs", request, expect=(202,))["id"]

    def wait_for(self, jid, pred, timeout, what):
        t = time.monotonic()
        while True:
            j = self.job(jid)
            if pred(j):
                return j
            if j["state"] in ("done", "failed", "cancelled") or time.monotonic() - t > timeout:
                raise RuntimeError("job %s: %s not seen within %.0f s (state %s, stage %s, step "
                                   "%s, error %s)" % (jid, what, time.monotonic() - t, j["state"],
                                                      j["stage"], j["step"], j["error"]))
            time.sleep(0.1)

    def wait_ended(self, jid, timeout=240.0):
        t = time.monotonic()
        while True:
            j = self.job(jid)
            if j["state"] in ("done", "failed", "cancelled"):
                return j
            if time.monotonic() - t > timeout:
                raise RuntimeError("job %s has not ended within %.0f s (state %s, stage %s)" %
                                   (jid, timeout, j["state"], j["stage"]))
            time.sleep(0.2)

    def health_ok(self, timeout=30.0):
        try:
            status, _, data = self.call("GET", "/api/v1/health", timeout=timeout)
            return status == 200 and json.loads(data).get("status") == "ok"
        except (OSError, ValueError, http.client.HTTPException):
            return False


def generate_request(image):
    """10 steps from the front view of the snowman: about 15 s on 2 busy cores, most of it the
    decode. Seed 42 (the default) gives the tiny model a surface to write; not every seed does."""
    return {"kind": "generate", "inputs": {"image": image}, "params": {"seed": 42, "steps": 10}}


def running_with_a_step(j):
    return j["state"] == "running" and j["step"] >= 1


def check_job_files(s, when):
    """Every file every job lists is fetchable, whole and the bytes on disk; no temporary name is
    listed; every file under a final name in the job folders is whole. Returns the temporaries
    left in the job folders."""
    jobs = s.json("GET", "/api/v1/jobs")["jobs"]
    for j in jobs:
        for name in j["files"]:
            if not check(".tmp" not in name and ".part" not in name,
                         "%s: job %s lists the temporary %s" % (when, j["id"], name)):
                continue
            status, _, data = s.call("GET", "/api/v1/jobs/%s/files/%s" % (j["id"], name))
            if not check(status == 200, "%s: job %s's listed %s: HTTP %d" %
                         (when, j["id"], name, status)):
                continue
            problem = whole(name, data)
            check(problem is None, "%s: job %s's %s as served is cut short: %s" %
                  (when, j["id"], name, problem))
            disk = os.path.join(s.data, "jobs", j["id"], name)
            with open(disk, "rb") as f:
                check(f.read() == data, "%s: job %s's %s served differs from the file on disk" %
                      (when, j["id"], name))
    temporaries = []
    root = os.path.join(s.data, "jobs")
    for d in sorted(os.listdir(root)):
        for name in sorted(os.listdir(os.path.join(root, d))):
            if ".tmp" in name or ".part" in name:
                temporaries.append(d + "/" + name)
                continue
            with open(os.path.join(root, d, name), "rb") as f:
                problem = whole(name, f.read())
            check(problem is None, "%s: jobs/%s/%s on disk is cut short: %s" %
                  (when, d, name, problem))
    return jobs, temporaries


# --- 3. clients that leave an event stream ------------------------------------------------------

def leave_event_stream(port, jid, variant):
    s = socket.create_connection((HOST, port), timeout=15)
    try:
        s.sendall(("GET /api/v1/jobs/%s/events HTTP/1.1\r\nHost: %s\r\n"
                   "Accept: text/event-stream\r\n\r\n" % (jid, HOST)).encode())
        if variant == 0:
            s.recv(8)  # a few bytes of the status line
        elif variant == 1:
            got = b""
            while b"\n\n" not in got.split(b"\r\n\r\n", 1)[-1] and len(got) < 65536:
                b = s.recv(4096)  # the headers and the first event
                if not b:
                    break
                got += b
        # variant 2: closed without reading anything
    finally:
        s.close()


def read_event_stream_to_done(port, jid, timeout):
    """Reads the job's whole event stream; returns the event names seen (None on a timeout)."""
    s = socket.create_connection((HOST, port), timeout=timeout)
    names = []
    try:
        s.sendall(("GET /api/v1/jobs/%s/events HTTP/1.1\r\nHost: %s\r\n\r\n" %
                   (jid, HOST)).encode())
        buf = b""
        t = time.monotonic()
        while time.monotonic() - t < timeout:
            b = s.recv(65536)
            if not b:
                break
            buf += b
            if b"event: done" in buf:
                break
        for line in buf.split(b"\n"):
            if line.startswith(b"event: "):
                names.append(line[7:].strip().decode())
    except socket.timeout:
        return None
    finally:
        s.close()
    return names


def check_held_streams(s, image):
    """40 event streams held open on a long job: each holds an HTTP thread, so the server streams
    to at most half of its 32 threads and answers the rest 503, and /health must not wait for
    them. The job has the most steps a request may ask for (1000, about 30 s on 2 idle cores;
    holding the streams takes under 10 s even on busy ones), so that it cannot end while the
    streams are held, and it is cancelled afterwards."""
    jid = s.submit({"kind": "generate", "inputs": {"image": image},
                    "params": {"seed": 42, "steps": 1000}})
    s.wait_for(jid, running_with_a_step, 120, "running with a step")
    held, statuses, slowest_connect = [], [], 0.0
    for i in range(40):
        t = time.monotonic()
        c = socket.create_connection((HOST, s.port), timeout=30)
        # The kernel completes the handshake while the listen queue has room, however busy the
        # server's threads are; a full queue drops the SYN and the client retries after 1 s.
        slowest_connect = max(slowest_connect, time.monotonic() - t)
        c.sendall(("GET /api/v1/jobs/%s/events HTTP/1.1\r\nHost: %s\r\n\r\n" %
                   (jid, HOST)).encode())
        held.append(c)
    for c in held:
        try:
            statuses.append(_status(c.recv(4096)))
        except socket.timeout:
            statuses.append(None)
    t = time.monotonic()
    ok = s.health_ok(timeout=30)
    health_while_held = time.monotonic() - t
    still_running = s.job(jid)["state"] == "running"
    for c in held:
        c.close()
    streaming = sum(1 for x in statuses if x == 200)
    refused = sum(1 for x in statuses if x == 503)
    check(still_running, "3. the long job %s was not running all through the held streams" % jid)
    check(slowest_connect < 0.9,
          "3. a connection of 40 opened at once took %.2f s: the listen queue was full"
          % slowest_connect)
    check(ok and health_while_held < 2.0,
          "3. /health took %.1f s while 40 event streams were held open" % health_while_held)
    check(streaming <= 16 and streaming + refused == len(held),
          "3. of 40 event streams held open, %d streamed and %d got 503 (others: %s); at most 16 "
          "may stream" % (streaming, refused, [x for x in statuses if x not in (200, 503)]))
    say("3. 40 event streams held open on a running job: %d streamed, %d got 503; slowest "
        "connect %.3f s; /health in %.2f s" % (streaming, refused, slowest_connect,
                                                health_while_held))
    s.json("POST", "/api/v1/jobs/%s/cancel" % jid, expect=(200, 202))
    j = s.wait_ended(jid)
    check(j["state"] == "cancelled", "3. the long job ended %s after its cancel" % j["state"])
    return {"held_streaming": streaming, "held_refused": refused,
            "slowest_connect_s": slowest_connect, "health_while_held_s": health_while_held}


def check_event_disconnects(s, jid):
    say("3. event streams left mid-job, job %s" % jid)
    j = s.wait_for(jid, running_with_a_step, 120, "running with a step")
    left = 0
    for i in range(6):
        leave_event_stream(s.port, jid, i % 3)
        left += 1
        time.sleep(0.2)
    # More streams than the server's HTTP threads (32), each left after its first event.
    burst = 40
    socks = []
    for i in range(burst):
        c = socket.create_connection((HOST, s.port), timeout=30)
        c.sendall(("GET /api/v1/jobs/%s/events HTTP/1.1\r\nHost: %s\r\n\r\n" %
                   (jid, HOST)).encode())
        socks.append(c)
    time.sleep(0.5)
    for c in socks:
        c.close()
    left += burst
    t = time.monotonic()
    ok = s.health_ok(timeout=30)
    health_after_burst = time.monotonic() - t
    check(ok, "3. /health did not answer 200 after %d event streams were left" % burst)
    check(health_after_burst < 10.0,
          "3. /health took %.1f s after %d event streams were left (more than the 5 s "
          "heartbeat that frees a left stream's thread, and a margin)" %
          (health_after_burst, burst))
    for i in range(6):
        if s.job(jid)["state"] != "running":
            break
        leave_event_stream(s.port, jid, i % 3)
        left += 1
        time.sleep(0.2)
    still_running = s.job(jid)["state"] == "running"
    names = read_event_stream_to_done(s.port, jid, 240)
    check(names is not None and names[-1:] == ["done"],
          "3. a full event stream after %d left ones did not end with 'event: done' (%s)" %
          (left, names if names is None else names[-5:]))
    j = s.wait_ended(jid)
    check(j["state"] == "done", "3. job %s ended %s (%s) after %d event streams were left" %
          (jid, j["state"], j["error"], left))
    check(s.health_ok(), "3. /health did not answer 200 after the job")
    say("3. %d event streams left (a burst of %d among them); /health after the burst in %.2f s; "
        "the job was still running after them: %s; it ended %s in %.1f s" %
        (left, burst, health_after_burst, still_running, j["state"], j["seconds"]))
    return {"left": left, "burst": burst, "health_after_burst_s": health_after_burst,
            "job_seconds": j["seconds"]}


# --- 1. killed during a job ---------------------------------------------------------------------

def check_kills(s, image, first_job, duration, kills, rng, deadline):
    """s: a running server whose job `first_job` ended done in `duration` s."""
    say("1. kills during a job (uninterrupted: %.1f s)" % duration)
    victim = s.submit(generate_request(image))
    report = []
    for k in range(kills):
        j = s.wait_for(victim, running_with_a_step, 180, "running with a step")
        if k == kills - 1 and kills > 1:
            # The last kill as the result is being written: once the decode's last step is seen
            # (polled every 10 ms), after a seeded 0-20 ms.
            t = time.monotonic()
            while time.monotonic() - t < 180:
                j = s.job(victim)
                if j["state"] != "running" or (j["stage"] == "decode" and j["steps"] > 0 and
                                               j["step"] == j["steps"]):
                    break
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, 0.02))
        else:
            # One moment in each k-th part of the run, seeded.
            target = rng.uniform(k / kills, (k + 1) / kills) * duration
            time.sleep(max(0.0, target - j["seconds"]))
        last = s.job(victim)
        s.kill()
        when = "1. kill %d (job %s killed at %.1f s of its run, stage %s step %d/%d)" % (
            k + 1, victim, last["seconds"], last["stage"], last["step"], last["steps"])
        say(when)
        s.start()
        j = s.job(victim)
        message = (j["error"] or {}).get("message", "")
        if j["state"] == "done":
            outcome = "done before the kill"
            check("result.glb" in j["files"],
                  "%s: done after the restart but lists no result.glb: %s" % (when, j["files"]))
        else:
            outcome = "failed"
            check(j["state"] == "failed" and STOPPED_MESSAGE in message,
                  "%s: after the restart the job is %s (%s), expected failed with '%s'" %
                  (when, j["state"], message, STOPPED_MESSAGE))
        jobs, temporaries = check_job_files(s, when)
        check(s.health_ok(), "%s: /health after the restart" % when)
        ids = sorted(x["id"] for x in jobs)
        check(first_job in ids and victim in ids,
              "%s: the restarted server lists %s" % (when, ids))
        # A job submitted to the restarted server runs; the last one to the end.
        nxt = s.submit(generate_request(image))
        check(nxt > victim, "%s: the new job's id %s does not follow %s" % (when, nxt, victim))
        last_round = k == kills - 1 or time.monotonic() > deadline
        if last_round:
            jn = s.wait_ended(nxt)
            check(jn["state"] == "done", "%s: the job submitted after the restart ended %s (%s)"
                  % (when, jn["state"], jn["error"]))
            check_job_files(s, when + ", its next job done")
            outcome += "; next job %s %s in %.1f s" % (nxt, jn["state"], jn["seconds"])
        else:
            s.wait_for(nxt, running_with_a_step, 180, "running after the restart")
            outcome += "; next job %s running" % nxt
        say("   -> %s; files of %d jobs whole; temporaries left in job folders: %s" %
            (outcome, len(jobs), temporaries or "none"))
        report.append({"kill_at_s": last["seconds"], "stage": last["stage"],
                       "step": "%d/%d" % (last["step"], last["steps"]), "outcome": outcome})
        victim = nxt
        if last_round:
            if k < kills - 1:
                say("1. time budget spent (--budget): %d of %d kills" % (k + 1, kills))
            break
    return report


# --- 2. clients that leave an upload ------------------------------------------------------------

def check_upload_disconnects(s, mesh_bytes, rng, times=20):
    say("2. uploads left mid-body (%d)" % times)
    assets = os.path.join(s.data, "assets")
    before = sorted(os.listdir(assets))
    declared = 2 * 1024 * 1024
    content = (mesh_bytes * (declared // len(mesh_bytes) + 1))[:declared - 400]
    body, ctype = multipart("file", "left.glb", content)
    body = body[:declared] + b" " * max(0, declared - len(body))
    head = ("POST /api/v1/assets HTTP/1.1\r\nHost: %s\r\nContent-Type: %s\r\n"
            "Content-Length: %d\r\n\r\n" % (HOST, ctype, declared)).encode()
    sent_sizes = []
    health_fails = 0
    for i in range(times):
        # Mostly ~10 KB; some much more, one all but the last byte.
        n = [10 * 1024, 10 * 1024, 10 * 1024, 300 * 1024, declared - 1][i % 5]
        n = min(declared - 1, n + rng.randrange(0, 1024))
        c = socket.create_connection((HOST, s.port), timeout=30)
        try:
            c.sendall(head + body[:n])
        finally:
            c.close()
        sent_sizes.append(n)
        if not s.health_ok(timeout=30):
            health_fails += 1
    check(health_fails == 0, "2. /health failed %d times after uploads were left" % health_fails)
    time.sleep(0.5)
    after = sorted(os.listdir(assets))
    added = sorted(set(after) - set(before))
    check(not added, "2. left uploads left files in <data>/assets: %s" % added)
    check(not [n for n in after if n.startswith("incoming-") or ".part" in n or ".tmp" in n],
          "2. staged or temporary files in <data>/assets: %s" % after)
    check(s.alive(), "2. the server exited (%s)" % s.stderr_tail())
    say("2. %d uploads of a declared %d bytes left after %d..%d bytes; /health 200 after each; "
        "<data>/assets: %d files before, %d after, new: %s" %
        (times, declared, min(sent_sizes), max(sent_sizes), len(before), len(after),
         added or "none"))
    return {"times": times, "files_before": len(before), "files_after": len(after)}


# --- 4. a flood of bad requests -----------------------------------------------------------------

def bad_requests(limit_bytes):
    """(name, request bytes, expected statuses; None among them: a closed connection is fine).
    The larger bodies are 64 KB, so that a body kept per request would show in the RSS."""
    pad = 64 * 1024
    absent = "f" * 64
    jsn = "application/json"
    big_ws = b" " * pad
    cases = [
        ("malformed JSON, 64 KB", request_bytes(
            "POST", "/api/v1/jobs", b'{"kind": "generate", "inputs": {"image": "' + b"a" * pad,
            jsn), (400,)),
        ("unknown job kind, 64 KB", request_bytes(
            "POST", "/api/v1/jobs", json.dumps({"kind": "k" * pad, "inputs": {}}).encode(), jsn),
         (400,)),
        ("unknown job kind", request_bytes(
            "POST", "/api/v1/jobs", b'{"kind": "explode", "inputs": {}}', jsn), (400,)),
        ("unknown key, 64 KB", request_bytes(
            "POST", "/api/v1/jobs", json.dumps({"kind": "generate", "inputs": {"image": absent},
                                                "x" * 16: "v" * pad}).encode(), jsn), (400,)),
        ("absent asset, 64 KB of whitespace", request_bytes(
            "POST", "/api/v1/jobs", big_ws + json.dumps(
                {"kind": "generate", "inputs": {"image": absent}}).encode(), jsn), (404,)),
        ("JSON array body, 64 KB", request_bytes(
            "POST", "/api/v1/jobs", json.dumps([1] * (pad // 3)).encode(), jsn), (400,)),
        ("render of an absent mesh, 64 KB", request_bytes(
            "POST", "/api/v1/render", big_ws + json.dumps({"mesh": absent}).encode(), jsn),
         (404,)),
        ("render, out of range size", request_bytes(
            "POST", "/api/v1/render", json.dumps({"mesh": absent, "size": 1e9}).encode(), jsn),
         (400,)),
        ("job id not 12 digits", request_bytes("GET", "/api/v1/jobs/abc"), (400,)),
        ("job id too long", request_bytes("GET", "/api/v1/jobs/" + "1" * 4000), (400,)),
        ("absent job", request_bytes("GET", "/api/v1/jobs/999999999999"), (404,)),
        ("cancel of an absent job", request_bytes("POST", "/api/v1/jobs/999999999998/cancel"),
         (404,)),
        ("removal of an absent job", request_bytes("DELETE", "/api/v1/jobs/999999999998"),
         (404,)),
        ("events of a bad id", request_bytes("GET", "/api/v1/jobs/12345/events"), (400,)),
        ("asset id not hex", request_bytes("GET", "/api/v1/assets/ZZZ/info"), (400,)),
        ("absent asset", request_bytes("GET", "/api/v1/assets/" + absent), (404,)),
        ("job file '..'", request_bytes(
            "GET", "/api/v1/jobs/000000000001/files/..%2F..%2Fassets"), (400, 404)),
        ("job file '..' of a bad id", request_bytes(
            "GET", "/api/v1/jobs/..%2F..%2Fetc/files/passwd"), (400, 404)),
        ("static '..'", request_bytes("GET", "/static/..%2F..%2F..%2Fetc%2Fpasswd"), (400, 404)),
        ("static '..' plain", request_bytes("GET", "/static/../../../etc/passwd"), (400, 404)),
        ("vendor '..'", request_bytes(
            "GET", "/vendor/three/build/../../../../../../etc/passwd"), (400, 404)),
        ("JSON to the upload", request_bytes(
            "POST", "/api/v1/assets", b'{"file": "x"}', jsn), (415,)),
        ("text body to jobs", request_bytes(  # a JSON endpoint takes application/json only
            "POST", "/api/v1/jobs", b"kind=edit&x=" + b"y" * pad, "text/plain"), (415,)),
        ("no endpoint", request_bytes("POST", "/api/v1/nothing", b"{}", jsn), (404,)),
        ("PUT on jobs", request_bytes("PUT", "/api/v1/jobs", b"{}", jsn), (400, 404, 405)),
    ]
    # Multipart: not a mesh (64 KB of text), empty, no 'file' field, truncated.
    body, ctype = multipart("file", "notes.txt", b"hello " * (pad // 6))
    cases.append(("upload of a file vecset does not read, 64 KB",
                  request_bytes("POST", "/api/v1/assets", body, ctype), (415,)))
    body, ctype = multipart("file", "empty.glb", b"")
    cases.append(("upload of an empty file", request_bytes("POST", "/api/v1/assets", body, ctype),
                  (400,)))
    body, ctype = multipart("other", "x.glb", b"glTF" + b"\0" * 64)
    cases.append(("upload without the field 'file'",
                  request_bytes("POST", "/api/v1/assets", body, ctype), (400,)))
    body, ctype = multipart("file", "cut.glb", b"glTF" + b"\1" * pad)
    cut = body[:-len("\r\n--vecsetFaultBoundary7--\r\n") - 7]
    cases.append(("truncated multipart, 64 KB",
                  request_bytes("POST", "/api/v1/assets", cut, ctype), (400,)))
    # A declared body over --max-upload-mb, sent whole (the server reads it to refuse it).
    over = b"a" * (limit_bytes + 1024)
    cases.append(("declared body over the limit", request_bytes(
        "POST", "/api/v1/assets", over, "multipart/form-data; boundary=x"), (413,)))
    cases.append(("declared JSON over the limit", request_bytes(
        "POST", "/api/v1/jobs", over, jsn), (413,)))
    # Garbage over raw sockets.
    for name, raw in [("garbage request line", b"GARBAGE\r\n\r\n"),
                      ("binary request line", bytes(range(1, 32)) + b"\xff\xfe\r\n\r\n"),
                      ("HTTP/9.9", b"GET /api/v1/health HTTP/9.9\r\nHost: 127.0.0.1\r\n\r\n"),
                      ("request line of 20 KB", b"GET /" + b"a" * 20000 + b" HTTP/1.1\r\n\r\n"),
                      ("header of 20 KB", b"GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1"
                       b"\r\nX-Pad: " + b"p" * 20000 + b"\r\n\r\n")]:
        cases.append((name, raw, (400, 413, 414, 431, 505, None)))
    return cases


def check_flood(s, limit_bytes, count, seconds):
    say("4. a flood of bad requests (%d at most, %.0f s at most)" % (count, seconds))
    cases = bad_requests(limit_bytes)
    wrong = {}
    stats = {}
    lock = threading.Lock()

    closed_at_once = []  # requests of the concurrent warm-up closed without an answer

    def send(case, at_once=False):
        name, raw, expected = case
        try:
            status, body = exchange(s.port, raw, timeout=30)
        except socket.timeout:
            status, body = "timeout", b""
        except OSError as e:
            status, body = "error %s" % e, b""
        with lock:
            if at_once and status is None:
                # 32 clients at once: a connection the server closed without an answer is
                # counted and printed, not failed (the flood below sends one at a time).
                closed_at_once.append(name)
                return
            stats.setdefault(name, {}).setdefault(status, 0)
            stats[name][status] += 1
            if status not in expected:
                wrong.setdefault(name, []).append(status)
            if b"root:" in body:
                wrong.setdefault(name + " (served /etc/passwd)", []).append(status)

    # Warm-up. The allocator gives threads arenas of their own (up to 8 per core), and an arena
    # keeps what its largest requests took. Sent one at a time, the requests reach the HTTP
    # threads as the scheduler wakes them, so on a busy machine threads that had served none
    # took their first large bodies during the measured flood (once 23 MiB). First every kind of
    # request from as many clients as the server has HTTP threads, at once; then 200 requests,
    # then passes of 500 until a pass adds less than 2 MiB (a leak of a 64 KB body per large
    # request, ~150 a pass, would add ~10 MB a pass and never settle), 12 passes at most.
    rss_start = s.proc_status("VmRSS")
    warm = 0

    def every_kind(offset):
        for i in range(len(cases)):
            send(cases[(offset + i) % len(cases)], at_once=True)

    clients = [threading.Thread(target=every_kind, args=(k,)) for k in range(HTTP_THREADS)]
    for t in clients:
        t.start()
    for t in clients:
        t.join()
    warm += HTTP_THREADS * len(cases)
    rss_parallel = s.proc_status("VmRSS")
    for i in range(200):
        send(cases[warm % len(cases)])
        warm += 1
    rss_200 = s.proc_status("VmRSS")
    previous = rss_200
    for _ in range(12):
        for i in range(500):
            send(cases[warm % len(cases)])
            warm += 1
        now = s.proc_status("VmRSS")
        if now - previous < 2 * 1024:
            break
        previous = now
    time.sleep(0.5)
    rss0, fd0, th0 = s.proc_status("VmRSS"), s.open_files(), s.proc_status("Threads")
    say("4. warm-up: VmRSS %.1f MiB at start, %.1f after %d bad requests from %d clients at "
        "once (%d closed without an answer%s), %.1f after 200 more, %.1f after %d in all" %
        (rss_start / 1024.0, rss_parallel / 1024.0, HTTP_THREADS * len(cases), HTTP_THREADS,
         len(closed_at_once), ": " + ", ".join(sorted(set(closed_at_once)))
         if closed_at_once else "", rss_200 / 1024.0, rss0 / 1024.0, warm))

    def flood(limit):
        t = time.monotonic()
        n = large = 0
        while n < limit and time.monotonic() - t < seconds:
            case = cases[n % len(cases)]
            send(case)
            n += 1
            large += len(case[1]) >= 60 * 1024
        return n, large, time.monotonic() - t

    sent, large, flood_s = flood(count)
    time.sleep(1.0)
    rss1, fd1, th1 = s.proc_status("VmRSS"), s.open_files(), s.proc_status("Threads")
    growth_mb = (rss1 - rss0) / 1024.0
    confirm = None
    if growth_mb >= RSS_GROWTH_BOUND_MB and s.alive():
        # Once more: a leak grows as much again.
        say("4. VmRSS grew %.1f MiB over %d bad requests (bound %.0f MiB): a second flood of as "
            "many" % (growth_mb, sent, RSS_GROWTH_BOUND_MB))
        sent2, large2, flood2_s = flood(sent)
        time.sleep(1.0)
        rss2 = s.proc_status("VmRSS")
        confirm = (sent2, large2, flood2_s, rss1, rss2, (rss2 - rss1) / 1024.0)
        say("4. the second flood: %d bad requests (%d large) in %.1f s, VmRSS %.1f -> %.1f MiB "
            "(%+.1f MiB)" % (sent2, large2, flood2_s, rss1 / 1024.0, rss2 / 1024.0, confirm[5]))
    check(s.alive(), "4. the server exited during the flood: %s" % s.stderr_tail())
    for name, statuses in sorted(wrong.items()):
        expected = [c[2] for c in cases if c[0] == name.split(" (")[0]]
        fail("4. '%s' got %s (expected %s)" % (name, sorted(set(map(str, statuses))),
                                                 expected[0] if expected else "?"))
    check(s.health_ok(), "4. /health after the flood")
    check(growth_mb < RSS_GROWTH_BOUND_MB or (confirm and confirm[5] < RSS_GROWTH_BOUND_MB),
          "4. VmRSS grew %.1f MiB over %d bad requests after the warm-up (bound %.0f MiB): "
          "%d kB -> %d kB%s" % (growth_mb, sent, RSS_GROWTH_BOUND_MB, rss0, rss1,
                                "; and %.1f MiB over a second flood of %d (%d kB -> %d kB)" %
                                (confirm[5], confirm[0], confirm[3], confirm[4])
                                if confirm else ""))
    check(fd1 - fd0 < FD_GROWTH_BOUND, "4. open files grew from %d to %d over the flood" %
          (fd0, fd1))
    say("4. %d bad requests (%d kinds, %d with a body of 64 KB or more, %.1f MB sent) in %.1f s "
        "(%.0f/s) after a warm-up of %d; VmRSS %.1f -> %.1f MiB (%+.1f MiB, bound %.0f MiB); "
        "open files %d -> %d; threads %d -> %d" %
        (sent, len(cases), large, sum(len(cases[i % len(cases)][1]) for i in range(sent)) / 1e6,
         flood_s, sent / max(flood_s, 1e-9), warm, rss0 / 1024.0, rss1 / 1024.0, growth_mb,
         RSS_GROWTH_BOUND_MB, fd0, fd1, th0, th1))
    for name, _, expected in cases:
        got = ", ".join("%s x%d" % (k, v) for k, v in sorted(stats.get(name, {}).items(),
                                                              key=lambda kv: str(kv[0])))
        print("     %-48s %s" % (name, got), flush=True)

    # A negative Content-Length: refused at once with 400 (the HTTP layer would read it as
    # 2^64 - 5 and answer only when its read of that body timed out, 5 s later).
    t = time.monotonic()
    status, _ = exchange(s.port, b"POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                         b"Content-Length: -5\r\nContent-Type: application/json\r\n\r\n{}",
                         timeout=30)
    took = time.monotonic() - t
    check(status == 400, "4. a negative Content-Length got HTTP %s, expected 400" % status)
    check(took < 2.0, "4. a negative Content-Length took %.1f s to refuse" % took)
    say("4. a negative Content-Length: HTTP %s after %.2f s" % (status, took))

    # A chunked body over the limit must be refused as a declared one is (before it is read).
    n_chunks = 4 * limit_bytes // 65536 + 1
    chunk = b" " * 65536
    body = b"".join(b"%x\r\n%s\r\n" % (len(chunk), chunk) for _ in range(n_chunks)) + b"0\r\n\r\n"
    raw = ("POST /api/v1/jobs HTTP/1.1\r\nHost: %s\r\nConnection: close\r\nContent-Type: "
           "application/json\r\nTransfer-Encoding: chunked\r\n\r\n" % HOST).encode() + body
    hwm0 = s.proc_status("VmHWM")
    results = []
    for i in range(3):
        status, answer = exchange(s.port, raw, timeout=60)
        results.append(status)
        ok = check(status == 411,
                   "4. a chunked body of %d bytes (over --max-upload-mb, %d bytes) got HTTP %s, "
                   "expected 411 before the body is read: %s" %
                   (n_chunks * len(chunk), limit_bytes, status, answer[:160]))
        if not ok:
            break
    hwm1 = s.proc_status("VmHWM")
    say("4. chunked bodies of %d bytes over a limit of %d: HTTP %s; VmHWM %.1f -> %.1f MiB" %
        (n_chunks * len(chunk), limit_bytes, results, hwm0 / 1024.0, hwm1 / 1024.0))
    return {"sent": sent, "seconds": flood_s, "warm": warm, "rss_start_kb": rss_start,
            "rss_parallel_kb": rss_parallel, "rss_200_kb": rss_200, "rss_before_kb": rss0,
            "rss_after_kb": rss1, "rss_second_flood_kb": confirm[4] if confirm else None,
            "fd_before": fd0, "fd_after": fd1}


# --- main ---------------------------------------------------------------------------------------

def can_run_here(vecset, model, demo):
    if not (os.path.isfile(vecset) and os.access(vecset, os.X_OK)):
        return "no program at %s" % vecset
    if not os.path.isdir(model):
        return "no model folder at %s" % model
    if not os.path.isfile(demo):
        return "no demo mesh at %s" % demo
    if not os.path.isfile("/proc/self/status"):
        return "no /proc (the RSS check reads /proc/<pid>/status)"
    try:
        probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        probe.bind((HOST, 0))
        probe.close()
    except OSError as e:
        return "cannot bind a port on %s: %s" % (HOST, e)
    return None


def first_server(a, vecset, model, mesh_bytes, logs, tmp, rng, servers, figures):
    """Checks 1-3 on one data folder."""
    s = Server(vecset, model, os.path.join(tmp, "data"), logs)
    servers.append(s)
    s.start()
    say("server on port %d, data %s" % (s.port, s.data))
    mesh = s.upload("snowman.glb", mesh_bytes)
    status, _, view = s.call("POST", "/api/v1/render",
                             {"mesh": mesh, "azimuth": 0, "elevation": 0, "size": 128})
    if status != 200 or whole("view.png", view):
        raise RuntimeError("POST /render: HTTP %d" % status)
    image = s.upload("view.png", view)
    first = s.submit(generate_request(image))
    if "3" in a.checks:
        figures["events"] = check_event_disconnects(s, first)
        figures["held_streams"] = check_held_streams(s, image)
    else:
        s.wait_ended(first)
    j = s.job(first)
    if not check(j["state"] == "done",
                 "the first job ended %s (%s)" % (j["state"], j["error"])):
        return
    duration = j["seconds"]
    check_job_files(s, "after the first job")
    if "1" in a.checks:
        figures["kills"] = check_kills(s, image, first, duration, max(1, a.kills), rng,
                                       T0 + a.budget)
    if "2" in a.checks:
        figures["uploads"] = check_upload_disconnects(s, mesh_bytes, rng)
    s.stop()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("vecset")
    ap.add_argument("model")
    ap.add_argument("--kills", type=int, default=3)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--flood", type=int, default=3000, help="bad requests at most")
    ap.add_argument("--flood-seconds", type=float, default=60.0)
    ap.add_argument("--budget", type=float, default=150.0,
                    help="seconds after which no further kill is started")
    ap.add_argument("--checks", default="1234", help="which checks to run (digits)")
    a = ap.parse_args()
    vecset, model = os.path.abspath(a.vecset), os.path.abspath(a.model)
    demo = os.path.join(REPO, "web", "demos", "snowman.glb")
    why = can_run_here(vecset, model, demo)
    if why:
        print("skipped:", why)
        return SKIP
    rng = random.Random(a.seed)
    tmp = tempfile.mkdtemp(prefix="vecset_serve_faults.")
    logs = os.path.join(tmp, "logs")
    os.makedirs(logs)
    servers = []
    figures = {}
    try:
        with open(demo, "rb") as f:
            mesh_bytes = f.read()
        if set(a.checks) & set("123"):
            first_server(a, vecset, model, mesh_bytes, logs, tmp, rng, servers, figures)
        if "4" in a.checks:
            limit_mb = 0.25
            f = Server(vecset, model, os.path.join(tmp, "data_flood"), logs,
                       ["--max-upload-mb", str(limit_mb)])
            servers.append(f)
            f.start()
            say("flood server on port %d (--max-upload-mb %g)" % (f.port, limit_mb))
            figures["flood"] = check_flood(f, int(limit_mb * 1024 * 1024), a.flood,
                                           a.flood_seconds)
            f.stop()
    except CannotRun as e:
        print("skipped:", e)
        return SKIP
    except (RuntimeError, OSError, ValueError, KeyError, http.client.HTTPException) as e:
        fail("stopped early: %s: %s" % (type(e).__name__, e))
        for srv in servers:
            if srv.proc is not None:
                print("--- %s stderr (exit %s):\n%s" % (srv.data, srv.proc.poll(),
                                                       srv.stderr_tail()), flush=True)
    finally:
        for srv in servers:
            srv.kill()
        shutil.rmtree(tmp, ignore_errors=True)
    say("total %.1f s" % (time.monotonic() - T0))
    print("figures:", json.dumps(figures, sort_keys=True), flush=True)
    if failures:
        print("%d failure(s):" % len(failures))
        for f_ in failures:
            print("  -", f_)
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
