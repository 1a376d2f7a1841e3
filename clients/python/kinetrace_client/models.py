"""The service's answers as dataclasses (the schemas of ``/openapi.json``). Each keeps the
JSON it was read from as ``raw``, so a field the server adds later is not lost."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional


class ApiError(Exception):
    """A 4xx or 5xx answer: its status and the ``ApiError`` body (``error``, and for a
    refused submission every problem in ``errors`` and ``problems``)."""

    def __init__(self, status: int, error: str, errors: Optional[List[str]] = None,
                 problems: Optional[List[Dict[str, Any]]] = None):
        self.status = status
        self.error = error
        self.errors = errors or []
        self.problems = problems or []
        lines = [f"HTTP {status}: {error}"] + [f"  {e}" for e in self.errors if e != error]
        super().__init__("\n".join(lines))


@dataclass
class FrameCounts:
    """A job's frames by state; ``checks_failed``: done frames one of whose checks failed."""

    total: int
    queued: int
    running: int
    done: int
    failed: int
    canceled: int
    checks_failed: int

    @classmethod
    def from_json(cls, v: Dict[str, Any]) -> "FrameCounts":
        return cls(**{k: int(v.get(k, 0)) for k in ("total", "queued", "running", "done", "failed", "canceled", "checks_failed")})


@dataclass
class Job:
    """One job (``GET /v1/jobs/{id}``)."""

    id: str
    name: str
    state: str
    priority: int
    progress: float
    frames: FrameCounts
    exit_code: Optional[int]
    error: Optional[str]
    created_at: float
    started_at: Optional[float]
    finished_at: Optional[float]
    elapsed_seconds: Optional[float]
    attempts: int
    version: int
    raw: Dict[str, Any] = field(repr=False, default_factory=dict)

    TERMINAL = ("completed", "failed", "canceled")

    @property
    def finished(self) -> bool:
        """Completed, failed or canceled."""
        return self.state in self.TERMINAL

    @classmethod
    def from_json(cls, v: Dict[str, Any]) -> "Job":
        return cls(
            id=v["id"], name=v["name"], state=v["state"], priority=int(v["priority"]),
            progress=float(v["progress"]), frames=FrameCounts.from_json(v["frames"]),
            exit_code=v.get("exit_code"), error=v.get("error"), created_at=v["created_at"],
            started_at=v.get("started_at"), finished_at=v.get("finished_at"),
            elapsed_seconds=v.get("elapsed_seconds"), attempts=int(v.get("attempts", 0)),
            version=int(v.get("version", 0)), raw=v,
        )


@dataclass
class CheckResult:
    """One check's result on one frame."""

    check: str
    passed: bool
    message: str
    subjects: List[str]
    values: List[Optional[float]]
    details: Any

    @classmethod
    def from_json(cls, v: Dict[str, Any]) -> "CheckResult":
        return cls(check=v["check"], passed=bool(v["passed"]), message=v.get("message", ""),
                   subjects=list(v.get("subjects", [])), values=list(v.get("values", [])), details=v.get("details"))


@dataclass
class Frame:
    """One frame of a job (``GET /v1/jobs/{id}/frames``)."""

    frame: int
    state: str
    passed: Optional[bool]
    checks: List[CheckResult]
    timings_ms: Dict[str, float]
    skipped: bool
    exr_sha256: Optional[str]
    png_sha256: Optional[str]
    checks_png_sha256: Optional[str]
    masks: List[str]
    error: Optional[str]
    raw: Dict[str, Any] = field(repr=False, default_factory=dict)

    @classmethod
    def from_json(cls, v: Dict[str, Any]) -> "Frame":
        checks = v.get("checks")
        timings = v.get("timings_ms")
        return cls(
            frame=int(v["frame"]), state=v["state"], passed=v.get("passed"),
            checks=[CheckResult.from_json(c) for c in checks] if isinstance(checks, list) else [],
            timings_ms=dict(timings) if isinstance(timings, dict) else {}, skipped=bool(v.get("skipped")),
            exr_sha256=v.get("exr_sha256"), png_sha256=v.get("png_sha256"),
            checks_png_sha256=v.get("checks_png_sha256"), masks=list(v.get("masks", [])),
            error=v.get("error"), raw=v,
        )


@dataclass
class Event:
    """One server-sent event of a job: its id (for ``Last-Event-ID``), kind (``state``,
    ``frame_started``, ``frame_done``, ``check_failed``, ...) and data."""

    id: int
    kind: str
    data: Dict[str, Any]
