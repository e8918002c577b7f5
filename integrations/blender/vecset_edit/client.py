"""HTTP client of `vecset serve` (docs/api.md), standard library only, no Blender needed.

    c = Client("http://127.0.0.1:8080", token=None)
    mesh = c.upload("snowman.glb")["id"]
    png = c.render(mesh, azimuth=0, elevation=0, size=512)
    png, camera = c.render_with_camera(mesh, azimuth=0, elevation=0, size=512)  # + where it sat
    job = c.submit_edit(mesh, edited_view=ev_id, mask=mask_id, azimuth=0, elevation=0)
    job = c.follow(job["id"], on_progress=print)      # SSE, polling as a fallback
    glb = c.download(job["id"], "result.glb")

Every API error ({"error": {"code", "message"}}) is raised as VecsetError(status, code, message);
a server that cannot be reached gives status 0 and code None.
"""

import json
import os
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid

API = "/api/v1"
FINAL_STATES = ("done", "failed", "cancelled")


class VecsetError(Exception):
    """An error answer of the API: HTTP status, the CLI's exit code and the message."""

    def __init__(self, status, code, message):
        super().__init__("HTTP %s, code %s: %s" % (status, code, message))
        self.status = status
        self.code = code
        self.message = message


class JobTimeout(VecsetError):
    """A job that did not end within the time given to Client.follow."""

    def __init__(self, job_id, seconds):
        super().__init__(0, None, "job %s: no end within %g s" % (job_id, seconds))


class ServerStopped(VecsetError):
    """The server stopped before the job ended (its event stream said 'stopped')."""

    def __init__(self, job_id):
        super().__init__(0, None, "the server stopped before job %s ended; start it again" %
                         job_id)


def parse_camera(text):
    """The X-Vecset-Camera header of a render as a dict, or None when missing or unreadable.

    {"eye": [x, y, z], "target": [x, y, z], "up": [x, y, z], "projection": "perspective" |
    "orthographic", "fov_deg": F, "ortho_half": H}: where the camera that made the picture sat,
    in the mesh's own glTF frame (+Y up).
    """
    if not text:
        return None
    try:
        c = json.loads(text)
    except ValueError:
        return None
    try:
        out = {k: [float(x) for x in c[k]] for k in ("eye", "target", "up")}
        if any(len(v) != 3 for v in out.values()):
            return None
        out["projection"] = ("orthographic" if c.get("projection") == "orthographic"
                             else "perspective")
        out["fov_deg"] = float(c.get("fov_deg") or 0.0)
        out["ortho_half"] = float(c.get("ortho_half") or 0.0)
    except (KeyError, TypeError, ValueError, AttributeError):
        return None
    return out


def _error_from_http(e):
    try:
        body = e.read()
    except Exception:  # noqa: BLE001 - a broken body still gives the status
        body = b""
    code, message = None, body.decode("utf-8", "replace").strip() or str(e.reason)
    try:
        err = json.loads(body.decode("utf-8"))["error"]
        code, message = err.get("code"), err.get("message", message)
    except (ValueError, KeyError, TypeError, AttributeError):
        pass
    return VecsetError(e.code, code, message)


class Client:
    """One server: base URL (with or without /api/v1) and an optional bearer token."""

    def __init__(self, url="http://127.0.0.1:8080", token=None, timeout=60.0):
        url = url.strip().rstrip("/")
        if not url.startswith(("http://", "https://")):
            url = "http://" + url
        if url.endswith(API):
            url = url[:-len(API)]
        self.url = url
        self.token = token or None
        self.timeout = timeout

    # -- plumbing ---------------------------------------------------------------------------

    def _request(self, method, path, body=None, headers=None, timeout=None):
        h = {"Accept": "application/json"}
        if self.token:
            h["Authorization"] = "Bearer " + self.token
        h.update(headers or {})
        req = urllib.request.Request(self.url + API + path, data=body, headers=h, method=method)
        try:
            return urllib.request.urlopen(req, timeout=timeout or self.timeout)
        except urllib.error.HTTPError as e:
            raise _error_from_http(e) from None
        except (urllib.error.URLError, socket.timeout, ConnectionError) as e:
            reason = getattr(e, "reason", e)
            raise VecsetError(0, None, "cannot reach %s: %s" % (self.url, reason)) from None

    def _json(self, method, path, payload=None, timeout=None):
        body, headers = None, {}
        if payload is not None:
            body = json.dumps(payload).encode("utf-8")
            headers["Content-Type"] = "application/json"
        with self._request(method, path, body, headers, timeout) as r:
            data = r.read()
        return json.loads(data.decode("utf-8")) if data else None

    def _bytes(self, method, path, payload=None, timeout=None):
        return self._bytes_and_headers(method, path, payload, timeout)[0]

    def _bytes_and_headers(self, method, path, payload=None, timeout=None):
        body, headers = None, {}
        if payload is not None:
            body = json.dumps(payload).encode("utf-8")
            headers["Content-Type"] = "application/json"
        headers["Accept"] = "*/*"
        with self._request(method, path, body, headers, timeout) as r:
            return r.read(), r.headers

    # -- endpoints --------------------------------------------------------------------------

    def health(self):
        """GET /health: status, version, model, queue, running job."""
        return self._json("GET", "/health")

    def schema(self):
        """GET /schema: job kinds with their inputs and parameters."""
        return self._json("GET", "/schema")

    def demos(self):
        """GET /demos: the bundled demo objects."""
        return self._json("GET", "/demos")["demos"]

    def upload(self, data, filename=None):
        """POST /assets (multipart field 'file'): a path or bytes -> the asset's info and id."""
        if isinstance(data, (str, os.PathLike)):
            filename = filename or os.path.basename(os.fspath(data))
            with open(data, "rb") as f:
                data = f.read()
        filename = (filename or "upload.bin").replace('"', "_").replace("\r", "").replace("\n", "")
        boundary = "vecset-" + uuid.uuid4().hex
        body = b"".join([
            b"--" + boundary.encode() + b"\r\n",
            b'Content-Disposition: form-data; name="file"; filename="' + filename.encode() +
            b'"\r\n',
            b"Content-Type: application/octet-stream\r\n\r\n",
            bytes(data),
            b"\r\n--" + boundary.encode() + b"--\r\n",
        ])
        headers = {"Content-Type": "multipart/form-data; boundary=" + boundary}
        with self._request("POST", "/assets", body, headers) as r:
            return json.loads(r.read().decode("utf-8"))

    def asset_info(self, asset_id):
        """GET /assets/{id}/info."""
        return self._json("GET", "/assets/%s/info" % asset_id)

    def asset(self, asset_id):
        """GET /assets/{id}: the file's bytes as uploaded."""
        return self._bytes("GET", "/assets/%s" % asset_id)

    def render(self, mesh, azimuth=0.0, elevation=0.0, size=512, pass_="color", distance=None,
               fov=None, projection=None, ortho_half=None):
        """POST /render -> PNG bytes of the edit's camera view of an uploaded mesh."""
        return self.render_with_camera(mesh, azimuth, elevation, size, pass_, distance, fov,
                                       projection, ortho_half)[0]

    def render_with_camera(self, mesh, azimuth=0.0, elevation=0.0, size=512, pass_="color",
                           distance=None, fov=None, projection=None, ortho_half=None):
        """POST /render -> (PNG bytes, camera): the view and where its camera sat.

        projection: None or "model" (the server's default: the model's own camera placed about
        the mesh as the edit frames it), "perspective" (distance, fov) or "orthographic"
        (distance, ortho_half), both looking at the origin. camera: parse_camera of the answer's
        X-Vecset-Camera header (the mesh's glTF frame), None from a server that sends none.
        """
        payload = {"mesh": mesh, "azimuth": float(azimuth), "elevation": float(elevation),
                   "size": int(size), "pass": pass_}
        if projection is not None:
            payload["projection"] = projection
        if distance is not None:
            payload["distance"] = float(distance)
        if fov is not None:
            payload["fov"] = float(fov)
        if ortho_half is not None:
            payload["ortho_half"] = float(ortho_half)
        data, headers = self._bytes_and_headers("POST", "/render", payload,
                                                timeout=max(self.timeout, 120.0))
        return data, parse_camera(headers.get("X-Vecset-Camera"))

    def submit(self, kind, inputs, params=None):
        """POST /jobs -> the job object (queued)."""
        payload = {"kind": kind, "inputs": inputs}
        if params is not None:
            payload["params"] = params
        return self._json("POST", "/jobs", payload)

    def submit_edit(self, mesh, edited_view, mask, azimuth=0.0, elevation=0.0, source_view=None,
                    **params):
        """An edit job; params: preset, seed, texture, diagnostics, edit={...}, projection
        ("model" unless given: the model's camera), distance, fov, ortho_half."""
        inputs = {"mesh": mesh, "edited_view": edited_view, "mask": mask}
        if source_view:
            inputs["source_view"] = source_view
        p = {"azimuth": float(azimuth), "elevation": float(elevation)}
        p.update({k: v for k, v in params.items() if v is not None})
        return self.submit("edit", inputs, p)

    def job(self, job_id):
        """GET /jobs/{id}."""
        return self._json("GET", "/jobs/%s" % job_id)

    def jobs_page(self, limit=None, after=None):
        """GET /jobs?limit=&after=: one page of jobs, newest first, as (jobs, next).

        limit: 1 to 500 (the server's 50 when None); after: the previous page's next. next is
        the id to pass as after for the following page, None on the last one.
        """
        query = {}
        if limit is not None:
            query["limit"] = str(int(limit))
        if after:
            query["after"] = str(after)
        path = "/jobs" + ("?" + urllib.parse.urlencode(query) if query else "")
        data = self._json("GET", path) or {}
        return list(data.get("jobs") or []), data.get("next") or None

    def jobs(self, page_size=None, max_jobs=None):
        """Every job of the server, newest first, following GET /jobs page by page.

        page_size: the jobs asked for per request (the server's default when None); max_jobs:
        stop once that many are listed (None: all of them).
        """
        out, seen, asked, after = [], set(), set(), None
        while True:
            asked.add(after)
            page, after = self.jobs_page(page_size, after)
            new = [job for job in page if job.get("id") not in seen]
            seen.update(job.get("id") for job in new)
            out.extend(new)
            if max_jobs is not None and len(out) >= max_jobs:
                return out[:max_jobs]
            # The last page; or a page with nothing new or a next already asked for, which
            # would go round for ever.
            if not after or not new or after in asked:
                return out

    def cancel(self, job_id):
        """POST /jobs/{id}/cancel -> the job object (VecsetError 409 when it has ended)."""
        return self._json("POST", "/jobs/%s/cancel" % job_id)

    def download(self, job_id, name, path=None):
        """GET /jobs/{id}/files/{name}: the bytes, also written to path when given."""
        data = self._bytes("GET", "/jobs/%s/files/%s" % (job_id, urllib.parse.quote(name)),
                           timeout=max(self.timeout, 120.0))
        if path:
            tmp = path + ".part"
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        return data

    # -- following a job --------------------------------------------------------------------

    def events(self, job_id, read_timeout=30.0):
        """Yields (event, data) of GET /jobs/{id}/events until the stream closes.

        data is the parsed JSON (the job object for 'progress', 'done' and 'stopped': the
        server stopped before the job ended, and the stream ends there). The server sends a
        heartbeat every 5 s, so a read that waits read_timeout seconds means a lost connection.
        """
        headers = {"Accept": "text/event-stream", "Cache-Control": "no-cache"}
        r = self._request("GET", "/jobs/%s/events" % job_id, headers=headers,
                          timeout=read_timeout)
        with r:
            event, data = "message", []
            while True:
                line = r.readline()
                if not line:
                    return
                line = line.decode("utf-8", "replace").rstrip("\r\n")
                if not line:
                    if data:
                        text = "\n".join(data)
                        try:
                            payload = json.loads(text)
                        except ValueError:
                            payload = text
                        yield event, payload
                        if event in ("done", "stopped"):
                            return
                    event, data = "message", []
                elif line.startswith(":"):
                    continue
                else:
                    field, _, value = line.partition(":")
                    value = value[1:] if value.startswith(" ") else value
                    if field == "event":
                        event = value
                    elif field == "data":
                        data.append(value)

    def follow(self, job_id, on_progress=None, on_log=None, use_sse=True, poll_interval=1.0,
               timeout=None, should_stop=None):
        """Waits for the job to end and returns its last job object.

        on_progress(job) is called on every update and on_log(message) on every log event.
        Server-sent events are used first; when the stream fails or ends early the job is
        polled every poll_interval seconds. should_stop() returning True ends the wait early
        (the job's current object is returned). timeout: seconds, None for no limit.
        """
        start = time.monotonic()
        job = None
        if use_sse:
            try:
                for event, data in self.events(job_id):
                    if event == "stopped":
                        raise ServerStopped(job_id)
                    if event in ("progress", "done") and isinstance(data, dict):
                        job = data
                        if on_progress:
                            on_progress(job)
                        if event == "done" or job.get("state") in FINAL_STATES:
                            return job
                    elif event == "log" and on_log:
                        on_log(data.get("message", "") if isinstance(data, dict) else str(data))
                    if should_stop and should_stop():
                        return job or self.job(job_id)
                    if timeout is not None and time.monotonic() - start > timeout:
                        raise JobTimeout(job_id, timeout)
            except (JobTimeout, ServerStopped):
                raise
            except VecsetError as e:
                if e.status != 0:
                    raise
            except (OSError, ValueError):
                pass  # fall back to polling
        last = None
        while True:
            job = self.job(job_id)
            key = (job.get("state"), job.get("stage"), job.get("step"))
            if on_progress and key != last:
                on_progress(job)
            last = key
            if job.get("state") in FINAL_STATES:
                return job
            if should_stop and should_stop():
                return job
            if timeout is not None and time.monotonic() - start > timeout:
                raise JobTimeout(job_id, timeout)
            time.sleep(poll_interval)


def describe_progress(job):
    """A one-line summary of a job object: state, stage, step/steps, ETA, queue position."""
    if not job:
        return ""
    state = job.get("state", "?")
    if state == "queued":
        pos = job.get("queue_position")
        return "queued" + ("" if pos is None else " (position %d)" % pos)
    parts = [state]
    if state == "running":
        if job.get("stage"):
            parts.append(str(job["stage"]))
        if job.get("steps"):
            parts.append("%s/%s" % (job.get("step", 0), job["steps"]))
        if job.get("eta_s") is not None:
            parts.append("ETA %.0f s" % job["eta_s"])
    elif state == "done" and job.get("seconds") is not None:
        parts.append("in %.1f s" % job["seconds"])
    elif state == "failed" and job.get("error"):
        parts.append(str(job["error"].get("message", "")))
    return " ".join(parts)
