"""Progress of a run: a rich progress bar on stderr, JSON lines on stdout, or nothing.

Every reporter gets the same calls: ``start(objects, grasps_expected, skipped)``, then
``object_done(id, grasps, expected, failed)`` once per object, then ``finish(summary)``.
The rate counts grasps finished in this run; the ETA is the expected grasps left over
that rate.
"""

from __future__ import annotations

import json
import sys
import time


class Counter:
    """The numbers every reporter shows."""

    def __init__(self):
        self.objects_total = self.objects_done = self.failed = self.skipped = 0
        self.grasps_expected = self.grasps_done = self.expected_done = 0
        self.t0 = time.monotonic()

    def start(self, objects: int, grasps_expected: int, skipped: int) -> None:
        self.objects_total, self.grasps_expected, self.skipped = objects, grasps_expected, skipped
        self.t0 = time.monotonic()

    def done(self, grasps: int, expected: int, failed: bool) -> None:
        self.objects_done += 1
        self.failed += int(failed)
        self.grasps_done += grasps
        self.expected_done += expected

    def numbers(self) -> dict:
        elapsed = time.monotonic() - self.t0
        rate = self.grasps_done / elapsed if elapsed > 0 else 0.0
        left = max(0, self.grasps_expected - self.expected_done)
        eta = left / rate if rate > 0 else None
        return {"objects_done": self.objects_done, "objects_total": self.objects_total,
                "failed": self.failed, "skipped": self.skipped, "grasps_done": self.grasps_done,
                "elapsed_s": round(elapsed, 3), "rate_grasps_per_s": round(rate, 2),
                "eta_s": None if eta is None else round(eta, 1)}


class QuietProgress(Counter):
    def start(self, objects, grasps_expected, skipped):
        super().start(objects, grasps_expected, skipped)

    def object_done(self, object_id, grasps, expected, failed):
        self.done(grasps, expected, failed)

    def finish(self, summary: dict) -> None:
        pass


class JsonProgress(QuietProgress):
    """One JSON object a line on ``stream``: ``start``, one ``object`` event per finished
    (or failed) object, and ``done``."""

    def __init__(self, stream=None):
        super().__init__()
        self.stream = stream or sys.stdout

    def _emit(self, event: dict) -> None:
        self.stream.write(json.dumps(event, allow_nan=False) + "\n")
        self.stream.flush()

    def start(self, objects, grasps_expected, skipped):
        super().start(objects, grasps_expected, skipped)
        self._emit({"event": "start", "objects_todo": objects, "grasps_expected": grasps_expected,
                    "skipped": skipped})

    def object_done(self, object_id, grasps, expected, failed):
        super().object_done(object_id, grasps, expected, failed)
        self._emit({"event": "object", "id": object_id, "status": "failed" if failed else "done",
                    "grasps": grasps, **self.numbers()})

    def finish(self, summary):
        self._emit({"event": "done", **self.numbers(), "exit_status": summary.get("exit_status")})


class RichProgress(QuietProgress):
    """A rich progress bar on stderr: objects and grasps done, rate, ETA."""

    def __init__(self):
        super().__init__()
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self._bar = Progress(TextColumn("[bold]graspq rank"), BarColumn(),
                             TextColumn("{task.fields[objects]}"), TextColumn("{task.fields[grasps]}"),
                             TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                             TextColumn("ETA"), TimeRemainingColumn(),
                             console=Console(stderr=True), transient=False)
        self._task = None

    def _fields(self) -> dict:
        n = self.numbers()
        fail = f", {n['failed']} failed" if n["failed"] else ""
        return {"objects": f"{n['objects_done']}/{n['objects_total']} objects{fail}",
                "grasps": f"{n['grasps_done']} grasps", "rate": f"{n['rate_grasps_per_s']:.1f} grasps/s"}

    def start(self, objects, grasps_expected, skipped):
        super().start(objects, grasps_expected, skipped)
        self._bar.start()
        if skipped:
            self._bar.console.print(f"{skipped} objects already complete: skipped")
        self._task = self._bar.add_task("rank", total=max(grasps_expected, 1), **self._fields())

    def object_done(self, object_id, grasps, expected, failed):
        super().object_done(object_id, grasps, expected, failed)
        if failed:
            self._bar.console.print(f"[red]failed[/red]: {object_id}")
        self._bar.update(self._task, completed=self.expected_done, **self._fields())

    def finish(self, summary):
        if self._task is not None:
            self._bar.update(self._task, completed=self.grasps_expected or 1, **self._fields())
        self._bar.stop()


def make_progress(mode: str, quiet: bool = False):
    """``auto`` (rich), ``rich``, ``json`` or ``none``; ``quiet`` wins over all."""
    if quiet or mode == "none":
        return QuietProgress()
    if mode == "json":
        return JsonProgress()
    return RichProgress()
