"""Progress of a run: a rich progress bar on stderr, JSON lines on stdout, or nothing.

Every reporter gets the same calls: ``start(objects, grasps_expected, skipped)``, then
``object_done(id, grasps, expected, failed, warning)`` once per object (``warning``: why
a complete object gave no grasps, else None), then ``finish(summary)`` (also after an
interruption: ``summary["interrupted"]`` says so).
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

    def fraction(self) -> float:
        """The share of the expected grasps done, 0 to 1."""
        return min(1.0, self.expected_done / self.grasps_expected) if self.grasps_expected else 0.0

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

    def object_done(self, object_id, grasps, expected, failed, warning=None):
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

    def object_done(self, object_id, grasps, expected, failed, warning=None):
        super().object_done(object_id, grasps, expected, failed)
        event = {"event": "object", "id": object_id, "status": "failed" if failed else "done",
                 "grasps": grasps, **self.numbers()}
        if warning:
            event["warning"] = warning
        self._emit(event)

    def finish(self, summary):
        self._emit({"event": "done", **self.numbers(), "exit_status": summary.get("exit_status"),
                    "interrupted": summary.get("interrupted")})


class RichProgress(QuietProgress):
    """A live progress line on stderr (rich): bar, objects and grasps done, rate, elapsed
    time and ETA, laid out by :class:`StatusLine` for the terminal's width."""

    def __init__(self, console=None):
        super().__init__()
        from rich.console import Console
        from rich.live import Live

        self.console = console or Console(stderr=True)
        self._live = Live(StatusLine(self), console=self.console, refresh_per_second=4, transient=False)

    def start(self, objects, grasps_expected, skipped):
        super().start(objects, grasps_expected, skipped)
        self._live.start()
        if skipped:
            self.console.print(f"{skipped} objects already complete: skipped")

    def object_done(self, object_id, grasps, expected, failed, warning=None):
        super().object_done(object_id, grasps, expected, failed, warning)
        from rich.markup import escape

        if failed:  # the reasons of both are listed at the end
            self.console.print(f"[red]failed[/red]: {escape(object_id)}", highlight=False)
        elif warning:
            self.console.print(f"[yellow]no grasps[/yellow]: {escape(object_id)}", highlight=False)
        self._live.refresh()

    def finish(self, summary):
        if not summary.get("interrupted"):
            self.expected_done = max(self.expected_done, self.grasps_expected)
        self._live.stop()
        if not self.console.is_terminal:  # a file or a pipe got the final line without its end
            self.console.line()


class StatusLine:
    """The bar's one line, laid out for the width it is drawn at: the elapsed time and the
    ETA always whole; the title, the rate, the grasps, the bar and the objects give way in
    that order when the line would not fit. Rich calls it at every refresh, so a resized
    terminal is followed."""

    BAR_MIN, BAR_MAX = 10, 40

    def __init__(self, counter: Counter, title: str = "graspq rank"):
        self.counter, self.title = counter, title

    def text(self, width: int):
        """The line as a rich ``Text`` of at most ``width`` cells (times first to go is none)."""
        from rich.text import Text

        n = self.counter.numbers()
        fail = f", {n['failed']} failed" if n["failed"] else ""
        times = f"{clock(n['elapsed_s'])} ETA {clock(n['eta_s'])}"
        parts = {"title": self.title, "bar": None, "objects": f"{n['objects_done']}/{n['objects_total']} objects{fail}",
                 "grasps": f"{n['grasps_done']} grasps", "rate": f"{n['rate_grasps_per_s']:.1f} grasps/s",
                 "times": times}
        for drop in ("title", "rate", "grasps", "bar", "objects"):
            if _width(parts, self.BAR_MIN) <= width:
                break
            parts.pop(drop)
        line = Text(no_wrap=True, overflow="ellipsis")
        for i, (name, value) in enumerate(parts.items()):
            if i:
                line.append(" ")
            if name == "bar":
                bar = min(self.BAR_MAX, width - _width(parts, 0))
                done = round(bar * self.counter.fraction())
                line.append("━" * done, style="bar.complete")
                line.append("━" * (bar - done), style="bar.back")
            else:
                line.append(value, style="bold" if name == "title" else "")
        return line

    def __rich_console__(self, console, options):
        yield self.text(options.max_width)


def _width(parts: dict, bar: int) -> int:
    return sum(bar if v is None else len(v) for v in parts.values()) + len(parts) - 1


def clock(seconds: float | None) -> str:
    """``H:MM:SS`` (``-:--:--`` when unknown).

    >>> clock(3725.4), clock(None)
    ('1:02:05', '-:--:--')
    """
    if seconds is None:
        return "-:--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def make_progress(mode: str, quiet: bool = False):
    """``auto`` (rich), ``rich``, ``json`` or ``none``; ``quiet`` wins over all."""
    if quiet or mode == "none":
        return QuietProgress()
    if mode == "json":
        return JsonProgress()
    return RichProgress()
