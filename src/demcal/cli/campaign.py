"""``demcal run``, ``demcal status`` and ``demcal report``: calibration campaigns.

::

    demcal run CAMPAIGN.toml --out DIR [--workers N] [--scheduler ADDR] [--retry-failed]
    demcal status DIR
    demcal report DIR

``run`` prints the number of runs and an estimated time first, then rich progress per stage and
per run with an ETA, then the campaign's warnings, the calibrated parameters, the validation
table and the report's path. A rerun on the same DIR resumes: finished runs are not done again
(docs/campaign.md).

Exit codes of ``run``: 0 the campaign finished and reached its target (``target_reached`` in
summary.json); 3 (:data:`EXIT_TARGET_NOT_REACHED`) it finished, wrote its summary and report,
but did not reach the target; 2 bad input, or another ``demcal run`` holds the folder (nothing
run; the message names it); 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from demcal.calibrate.campaign import _g, decision_line
from demcal.errors import InputFileError

#: exit code of ``demcal run`` when the campaign finished without reaching its target
EXIT_TARGET_NOT_REACHED = 3

STAGE_TITLES = {
    "single_factor": "single-factor tests",
    "screening": "screening (two-level factorial)",
    "steepest_ascent": "steepest ascent",
    "box_behnken": "Box–Behnken",
    "optimization": "optimisation + confirmation",
    "validation": "validation",
}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run``, ``status`` and ``report``."""
    p = sub.add_parser("run", help="run (or resume) a calibration campaign")
    p.add_argument("campaign", help="campaign TOML (see docs/campaign.md)")
    p.add_argument("--out", required=True, help="campaign folder (store, curves, report)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (0 = cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    p.add_argument("--retry-failed", action="store_true", help="try failed runs again")
    p.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    p.set_defaults(func=cmd_run)

    s = sub.add_parser("status", help="what a campaign folder holds: stages, runs, failures")
    s.add_argument("dir", help="campaign folder")
    s.add_argument("--json", action="store_true", help="print the status as JSON")
    s.set_defaults(func=cmd_status)

    r = sub.add_parser("report", help="write the HTML/Markdown report of a campaign folder")
    r.add_argument("dir", help="campaign folder")
    r.add_argument(
        "--check", action="store_true", help="open the page in headless Chromium and check it"
    )
    r.set_defaults(func=cmd_report)


class RichProgress:
    """Draws the campaign's progress with rich: one bar per stage, the ETA of the stage."""

    def __init__(self, console: Console, total_runs: int, workers: int):
        self.console = console
        self.total = total_runs
        self.workers = max(1, workers)
        self.bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[last]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        self.tasks: dict[str, Any] = {}
        self.times: list[float] = []
        self.failed = 0
        self.estimate_shown = False

    def __enter__(self) -> RichProgress:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def stage_started(self, name: str, n_runs: int, n_todo: int) -> None:
        title = STAGE_TITLES.get(name, name)
        if name not in self.tasks:
            desc = f"{title}: {n_runs} runs" + (
                f" ({n_runs - n_todo} reused)" if n_todo < n_runs else ""
            )
            self.tasks[name] = self.bar.add_task(desc, total=max(n_todo, 1), last="")
            if n_todo == 0:
                self.bar.update(self.tasks[name], completed=1, last="all stored")
        else:  # steepest ascent asks in batches
            t = self.tasks[name]
            task = self.bar.tasks[t]
            done = task.completed if task.fields.get("last") != "all stored" else 0
            desc = f"{STAGE_TITLES.get(name, name)}: {n_runs} runs"
            self.bar.update(t, total=done + max(n_todo, 0) or 1, completed=done, description=desc)
            if n_todo:
                self.bar.update(t, last="")

    def run_finished(self, stage: str, label: str, ok: bool, wall_time_s: float) -> None:
        t = self.tasks.get(stage)
        if ok:
            self.times.append(wall_time_s)
        else:
            self.failed += 1
        if t is not None:
            self.bar.update(t, advance=1, last=f"{label} {'ok' if ok else 'FAILED'}")
        if ok and not self.estimate_shown:
            self.estimate_shown = True
            est = self.total * wall_time_s / self.workers
            self.console.log(
                f"first run took {wall_time_s:.1f} s: the campaign takes about "
                f"{_dur(est)} ({self.total} runs on {self.workers} worker(s))"
            )

    def stage_finished(self, name: str, decision: dict[str, Any]) -> None:
        line = decision_line(name, decision)
        if line:
            self.console.log(f"[bold]{STAGE_TITLES.get(name, name)}[/]: {line}")

    def message(self, text: str) -> None:
        self.console.log(text)


def _dur(s: float | None) -> str:
    if s is None:
        return "unknown"
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def cmd_run(args: argparse.Namespace) -> int:
    from demcal.calibrate.campaign import Campaign
    from demcal.calibrate.config import load_campaign_config
    from demcal.calibrate.lock import check_free

    console = Console(stderr=False)
    path = Path(args.campaign)
    cfg = load_campaign_config(path)
    # one runner per folder: refuse before starting workers if another run holds it (the lock
    # itself is taken atomically when the campaign opens its store)
    check_free(args.out)
    camp = Campaign(
        cfg,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        retry_failed=args.retry_failed,
        source_text=path.read_text(),
    )
    plan = camp.plan()
    camp.resolver.check()
    workers = camp.executor.workers
    est = plan["estimated_s"]
    if est is not None:
        est = plan["total"] * plan["mean_run_s"] / workers
    console.print(
        f"[bold]{cfg.campaign.name}[/]: up to {plan['total']} runs "
        f"({', '.join(f'{k} {v}' for k, v in plan['runs'].items())}) on "
        f"{camp.executor.describe()}; estimated time: "
        + (
            f"{_dur(est)} (from {plan['mean_run_s']:.1f} s per stored run)"
            if est is not None
            else "known after the first run"
        )
    )
    t0 = time.perf_counter()
    with RichProgress(console, plan["total"], workers) as prog:
        camp.progress = prog
        summary = camp.run()
    print_summary(console, summary)
    console.print(f"wall time this session: {_dur(time.perf_counter() - t0)}")
    if not args.no_report:
        from demcal.report.html import write_report
        from demcal.results import CampaignResults

        # the report reads the folder; the summary is the one the campaign just wrote
        paths = write_report(args.out, CampaignResults(args.out, summary=summary))
        console.print(f"report: {paths['html']}", soft_wrap=True, highlight=False)
        console.print(f"        {paths['markdown']}", soft_wrap=True, highlight=False)
    console.print(f"summary: {Path(args.out) / 'summary.json'}", soft_wrap=True, highlight=False)
    if not summary.get("target_reached"):
        console.print(
            f"[bold red]target not reached[/]: exit code {EXIT_TARGET_NOT_REACHED}",
            highlight=False,
        )
        return EXIT_TARGET_NOT_REACHED
    return 0


def print_summary(console: Console, s: dict[str, Any]) -> None:
    """The warnings, the calibrated parameters, target and confirmation, validation table."""
    for w in s.get("warnings") or []:
        console.print(f"[bold yellow]warning[/]: {w['message']}", highlight=False)
    t = Table(title="calibrated parameters")
    t.add_column("parameter")
    t.add_column("value", justify="right")
    t.add_column("interval", justify="right")
    iv = s.get("intervals") or {}
    for k, v in (s.get("calibrated") or {}).items():
        i = iv.get(k)
        t.add_row(k, f"{v:.5g}", "—" if not i else f"{i[0]:.4g} – {i[1]:.4g}")
    console.print(t)
    if s.get("responses") and s.get("method", "chain") != "bayesian":
        console.print(
            f"every response within its band: {'yes' if s.get('target_reached') else 'NO'}",
            highlight=False,
        )
    elif s.get("target_tolerance_N") is not None:
        console.print(
            f"target reached: {'yes' if s.get('target_reached') else 'NO'} "
            f"(band ± {s['target_tolerance_N']:.3g} N)",
            highlight=False,
        )
    if not s.get("responses"):
        console.print(
            f"target {_g(s.get('target_N'))} N, predicted {_g(s.get('predicted_N'))} N, "
            f"confirmation run {_g(s.get('simulated_N'))} N"
            + (
                f" (E = {100 * s['relative_error']:.2f} %)"
                if s.get("relative_error") is not None
                else ""
            )
        )
    if s.get("responses"):  # [[responses]]: every response against its band
        r_t = Table(title="responses (confirmation mean of n packings)")
        for c in ("response", "test", "index", "measured", "simulated", "n", "error", "band"):
            r_t.add_column(c, justify="left" if c in ("response", "test", "index") else "right")
        for r in s["responses"]:
            e = r.get("relative_error")
            r_t.add_row(
                str(r.get("name")),
                str(r["test"]),
                str(r["index"]),
                _g(r["measured"]),
                _g(r.get("simulated")),
                str(r.get("n")),
                "—" if e is None else f"{100 * e:.1f} %",
                "—"
                if r.get("band") is None
                else f"± {r['band']:.3g} ({'in' if r.get('within_band') else 'OUT'})",
            )
        console.print(r_t)
        if s.get("undetermined"):
            console.print(
                "not determined by the responses: " + ", ".join(s["undetermined"]),
                highlight=False,
            )
    if s.get("validation"):
        v = Table(title="validation")
        for c in ("test", "simulated (N)", "measured (N)", "relative error"):
            v.add_column(c, justify="right" if c != "test" else "left")
        for test, r in s["validation"].items():
            v.add_row(
                test,
                _g(r["simulated"]),
                _g(r["measured"]),
                "—" if r["rel_error"] is None else f"{100 * r['rel_error']:.1f} %",
            )
        console.print(v)
    console.print(f"runs: {s['runs_total']} ({s['runs_failed']} failed)")


def status_dict(out_dir: str | Path) -> dict[str, Any]:
    """What ``demcal status`` shows, as data."""
    from demcal.calibrate.lock import live_holder
    from demcal.calibrate.store import Store

    holder = live_holder(out_dir)
    with Store(out_dir, create=False) as st:
        stages = st.stages()
        runs = st.campaign_runs()
        all_runs = st.runs()
        counts = st.counts(runs)
        failed = [
            {"id": r.id, "stage": r.stage, "point": r.point, "test": r.test, "error": r.error}
            for r in runs
            if r.status == "failed"
        ]
        return {
            "campaign": (st.get_meta("config") or {}).get("campaign", {}).get("name"),
            "stages": {k: v[0] for k, v in stages.items()},
            "runs": counts,
            "runs_in_store": len(all_runs),
            "failed": failed,
            "wall_time_s": st.get_meta("wall_time_s", 0.0),
            # the `demcal run` that holds the folder now (calibrate/lock.py), or None
            "runner": None
            if holder is None
            else {
                "host": holder.host,
                "pid": holder.pid,
                "started_at": holder.started_at,
                "command": holder.command,
                "describe": holder.describe(),
            },
            "summary": json.loads((Path(out_dir) / "summary.json").read_text())
            if (Path(out_dir) / "summary.json").is_file()
            else None,
        }


def cmd_status(args: argparse.Namespace) -> int:
    d = Path(args.dir)
    if not (d / "campaign.sqlite").is_file():
        raise InputFileError(str(d), "not a campaign folder (no campaign.sqlite)")
    info = status_dict(d)
    console = Console()
    if args.json:
        console.print_json(json.dumps(info, default=str))
        return 0
    console.print(f"[bold]{info['campaign']}[/] in {d}")
    if info["runner"] is not None:
        console.print(f"running now: {info['runner']['describe']}", highlight=False)
    t = Table(title="stages")
    t.add_column("stage")
    t.add_column("status")
    for k, v in info["stages"].items():
        t.add_row(STAGE_TITLES.get(k, k), v)
    console.print(t)
    r = info["runs"]
    console.print(
        f"runs: {sum(r.values())} in this campaign — done {r['done']}, failed {r['failed']}, "
        f"pending {r['pending']}, running {r['running']}; {info['runs_in_store']} in the store"
    )
    for f in info["failed"]:
        console.print(
            f"  failed run {f['id']} ({f['stage']} {f['point']} {f['test']}): {f['error']}"
        )
    if info["summary"]:
        print_summary(console, info["summary"])
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from demcal.calibrate.campaign import build_summary
    from demcal.calibrate.config import campaign_config_from_stored
    from demcal.calibrate.store import Store
    from demcal.report.html import write_report
    from demcal.results import CampaignResults

    d = Path(args.dir)
    if not (d / "campaign.sqlite").is_file():
        raise InputFileError(str(d), "not a campaign folder (no campaign.sqlite)")
    # the summary of what the store holds now (summary.json is stale or missing after an
    # interrupted run), handed to the report with the folder's results
    with Store(d, create=False) as st:
        cfg = campaign_config_from_stored(dict(st.get_meta("config") or {}))
        summary = build_summary(st, cfg)
    paths = write_report(d, CampaignResults(d, summary=summary))
    console = Console()
    console.print(f"report: {paths['html']}", soft_wrap=True, highlight=False)
    console.print(f"        {paths['markdown']}", soft_wrap=True, highlight=False)
    console.print(f"tables: {paths['tables']}", soft_wrap=True, highlight=False)
    if args.check:
        from demcal.report.browser import check_page

        chk = check_page(paths["html"])
        bad = [i for i in chk.images if not (i["complete"] and i["naturalWidth"])]
        console.print(
            f"chromium: {len(chk.images)} figures, {len(bad)} not shown, "
            f"{len(chk.console_errors)} console errors"
        )
        for e in chk.console_errors:
            console.print(f"  {e}")
        return 0 if chk.ok else 1
    return 0
