"""Python client of the kinetrace job service (``kinetrace serve``).

    from kinetrace_client import Client
    with Client("http://127.0.0.1:8080", token="...") as k:
        job = k.submit("shots/fox_run.job.json", priority=60, wait=True)
        failed = [f.frame for f in k.frames(job.id, passed=False)]
        k.download(job.id, "renders/fox_run")
"""

from .client import Client
from .files import JobFileError, collect_files
from .models import ApiError, CheckResult, Event, Frame, FrameCounts, Job

__all__ = ["ApiError", "CheckResult", "Client", "Event", "Frame", "FrameCounts", "Job", "JobFileError", "collect_files"]
