"""The client: one :class:`Client` per server.

A thin layer written by hand over ``httpx`` rather than code generated from
``/openapi.json``: the API is a dozen routes, and what a pipeline needs beyond them is not in
any OpenAPI document: which files a job uploads (:mod:`kinetrace_client.files`, the rules of
``kinetrace submit``), following server-sent events, and downloads written whole or not at all.
A generator would give the routes and still leave all three to write, plus a generated
package to keep in step with the server.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional

import httpx

from .files import collect_files
from .models import ApiError, Event, Frame, Job


def _error(r: httpx.Response) -> ApiError:
    try:
        body = r.json()
    except ValueError:
        body = None
    if isinstance(body, dict) and isinstance(body.get("error"), str):
        return ApiError(r.status_code, body["error"], body.get("errors"), body.get("problems"))
    return ApiError(r.status_code, r.text.strip() or r.reason_phrase)


def _sse(lines: Iterator[str]) -> Iterator[Event]:
    """Server-sent events (the WHATWG format: ``id:``, ``event:``, ``data:`` lines, a blank
    line ends an event). Hand-written: a dozen lines, where a package would add a dependency."""
    ev_id, kind, data = 0, "message", []
    for line in lines:
        if line == "":
            if data:
                yield Event(ev_id, kind, json.loads("\n".join(data)))
            kind, data = "message", []
        elif line.startswith(":"):
            continue
        else:
            name, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if name == "id":
                ev_id = int(value)
            elif name == "event":
                kind = value
            elif name == "data":
                data.append(value)


class Client:
    """A kinetrace server at ``url`` (``http://127.0.0.1:8080``), with its access token when
    it has one (sent as ``Authorization: Bearer``; never in a URL)."""

    def __init__(self, url: str, token: Optional[str] = None, timeout: float = 60.0):
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.url = url.rstrip("/")
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)

    def close(self) -> None:
        """Closes the connections."""
        self._http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _call(self, method: str, path: str, **kw: Any) -> httpx.Response:
        r = self._http.request(method, path, **kw)
        if r.status_code >= 400:
            raise _error(r)
        return r

    # ------------------------------------------------------------------ jobs

    def submit(self, job_path: "os.PathLike[str] | str", priority: Optional[int] = None, wait: bool = False,
               idempotency_key: Optional[str] = None) -> Job:
        """Uploads the job and every file it uses (as ``kinetrace submit`` does) and returns the
        queued job, or with ``wait`` the job once it has finished. A refused job raises
        :class:`ApiError` with every problem in ``errors``."""
        job_path = Path(job_path)
        text, files = collect_files(job_path)
        parts = [("job", (job_path.name, text, "application/json"))]
        for name, path in files:
            parts.append((name, (name, path.read_bytes(), "application/octet-stream")))
        params = {"priority": priority} if priority is not None else None
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else None
        job = Job.from_json(self._call("POST", "/v1/jobs", files=parts, params=params, headers=headers).json())
        return self.wait(job.id) if wait else job

    def jobs(self, state: Optional[str] = None) -> List[Job]:
        """Every job, newest first (read page by page), or only those in ``state``."""
        out: List[Job] = []
        while True:
            params: Dict[str, Any] = {"limit": 500, "offset": len(out)}
            if state:
                params["state"] = state
            page = self._call("GET", "/v1/jobs", params=params).json()
            out.extend(Job.from_json(j) for j in page["jobs"])
            if not page["jobs"] or len(out) >= page["total"]:
                return out

    def job(self, job_id: str) -> Job:
        """One job."""
        return Job.from_json(self._call("GET", f"/v1/jobs/{job_id}").json())

    def frames(self, job_id: str, state: Optional[str] = None, passed: Optional[bool] = None) -> List[Frame]:
        """Every frame of a job in frame order, or those in ``state`` / whose checks ``passed``."""
        out: List[Frame] = []
        while True:
            params: Dict[str, Any] = {"limit": 1000, "offset": len(out)}
            if state:
                params["state"] = state
            if passed is not None:
                params["passed"] = "true" if passed else "false"
            page = self._call("GET", f"/v1/jobs/{job_id}/frames", params=params).json()
            out.extend(Frame.from_json(f) for f in page["frames"])
            if not page["frames"] or len(out) >= page["total"]:
                return out

    def spec(self, job_id: str) -> Dict[str, Any]:
        """The job document with every default filled in."""
        return self._call("GET", f"/v1/jobs/{job_id}/spec").json()

    def report(self, job_id: str) -> Dict[str, Any]:
        """The job's report.json, as ``kinetrace render`` writes it."""
        return self._call("GET", f"/v1/jobs/{job_id}/report").json()

    def cancel(self, job_id: str) -> Job:
        """Cancels a queued or running job (a running one stops within seconds)."""
        return Job.from_json(self._call("POST", f"/v1/jobs/{job_id}/cancel").json())

    def retry(self, job_id: str) -> Job:
        """Runs a failed or canceled job again (its unfinished frames)."""
        return Job.from_json(self._call("POST", f"/v1/jobs/{job_id}/retry").json())

    def set_priority(self, job_id: str, priority: int) -> Job:
        """Changes a job's priority (0 to 100)."""
        return Job.from_json(self._call("POST", f"/v1/jobs/{job_id}/priority", json={"priority": priority}).json())

    # ------------------------------------------------------------------ events

    def events(self, job_id: str, last_event_id: Optional[int] = None) -> Iterator[Event]:
        """The job's events as they happen, from its first (or after ``last_event_id``); the
        iterator ends when the job has finished and its last event is sent."""
        headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
        timeout = httpx.Timeout(self._http.timeout.connect, read=None)
        with self._http.stream("GET", f"/v1/jobs/{job_id}/events", headers=headers, timeout=timeout) as r:
            if r.status_code >= 400:
                r.read()
                raise _error(r)
            yield from _sse(r.iter_lines())

    def wait(self, job_id: str, timeout: Optional[float] = None) -> Job:
        """Follows the job's events until it has finished, and returns it. With ``timeout``
        (seconds) raises ``TimeoutError`` when it has not finished by then."""
        deadline = None if timeout is None else time.monotonic() + timeout
        last: Optional[int] = None
        while True:
            job = self.job(job_id)
            if job.finished:
                return job
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} is still {job.state} after {timeout} s")
            try:
                for ev in self.events(job_id, last):
                    last = ev.id
                    if deadline is not None and time.monotonic() > deadline:
                        break
            except httpx.TransportError:
                time.sleep(1.0)  # the server restarted: reconnect from the last event seen

    # ------------------------------------------------------------------ files

    def _download(self, path: str, dest: Path) -> Path:
        part = dest.with_name(dest.name + ".part")
        with self._http.stream("GET", path) as r:
            if r.status_code >= 400:
                r.read()
                raise _error(r)
            with open(part, "wb") as f:
                for chunk in r.iter_bytes():
                    f.write(chunk)
                f.flush()
                os.fsync(f.fileno())
        os.replace(part, dest)
        return dest

    def download(self, job_id: str, directory: "os.PathLike[str] | str") -> List[Path]:
        """Writes the job's finished frames into ``directory`` under the names ``kinetrace
        render`` gives them (``<name>.<frame>.exr``, ``.png``, ``.checks.png``: the check
        overlay, where the job drew one) and its report; returns the files written."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        job = self.job(job_id)
        written: List[Path] = []
        for f in self.frames(job_id, state="done"):
            stem = f"{job.name}.{f.frame:04d}"  # jobs::pipeline::frame_stem: Rust's {:04} pads like this
            base = f"/v1/jobs/{job_id}/frames/{f.frame}"
            written.append(self._download(base, directory / f"{stem}.exr"))
            if f.png_sha256:
                written.append(self._download(base + "?format=png", directory / f"{stem}.png"))
            if f.checks_png_sha256:
                written.append(self._download(base + "?format=checks", directory / f"{stem}.checks.png"))
        if written:
            written.append(self._download(f"/v1/jobs/{job_id}/report", directory / f"{job.name}.report.json"))
        return written
