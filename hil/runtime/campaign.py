"""A campaign's runs on Dask (docs/campaigns.md): the matrix of hil.io.files.campaign, each point an ordinary
run (session.run, as `hil-bench run` does it) on a worker, the results collected into one table.

One code path for both clusters: a LocalCluster of one single-threaded worker process per core made here,
or an existing scheduler's (`--scheduler tcp://HOST:PORT`); the runs are submitted to its Client and
gathered as they finish. Every run is lockstep with its BCU embedded on an in-process bus of its own
(load_campaign refuses other benches), so where it runs changes nothing in its record. Runs whose record
is finished are not run again (resume); a run that fails or raises is a row of the table, never the end
of the campaign.
"""

from __future__ import annotations

import dataclasses
import os
import time
import traceback
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.config import BenchConfig, ScenarioConfig
from hil.errors import ConfigError, HilError, UsageError, one_line
from hil.io.files.campaign import Campaign, write_vehicle
from hil.io.record import campaign as record
from hil.io.record.campaign import RunOutcome

CONNECT_TIMEOUT_S = 10.0  # an existing scheduler that does not answer in this long is a bad --scheduler


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one run: everything resolved, every path absolute (a worker's working
    directory is its own)."""

    name: str
    out_dir: Path
    bench: BenchConfig
    scenario: ScenarioConfig
    scenario_dir: Path
    steps: int = 0  # its length in plant steps: the longest runs go first (the campaign ends sooner)


def run_task(task: RunTask) -> dict[str, Any]:
    """One run, on a worker: what an earlier attempt left is set aside, then session.run as for `hil-bench
    run`. Returns its summary, or the error it raised (a failed run is a result, not a lost task)."""
    from hil.runtime import session

    started = time.perf_counter()
    try:
        record.set_aside(task.out_dir)
        summary = session.run(task.bench, task.scenario, task.out_dir, task.scenario_dir)
        return {"summary": summary, "wall_s": time.perf_counter() - started}
    except Exception as e:  # any failure of one run is that run's result
        text = str(e) if isinstance(e, HilError) else f"{type(e).__name__}: {e}"
        return {
            "error": one_line(text, 500),
            "traceback": traceback.format_exc(),
            "wall_s": time.perf_counter() - started,
        }


def outcome_of(task_name: str, columns: tuple[tuple[str, Any], ...], result: dict[str, Any]) -> RunOutcome:
    return RunOutcome(
        task_name,
        columns,
        summary=result.get("summary"),
        error=result.get("error"),
        wall_s=result.get("wall_s"),
        traceback=result.get("traceback"),
    )


def prepare(campaign: Campaign, out: Path) -> tuple[list[RunOutcome | None], list[tuple[int, RunTask]]]:
    """Each point: finished (its summary read: resumed) or a task to run, with its vehicle file written and
    the run planned as the session will plan it (plan(): schedule, trace, SOC, criteria and faults against
    the run's length), so a point that cannot run is an error before any runs."""
    from hil.runtime.plan import plan

    outcomes: list[RunOutcome | None] = []
    tasks: list[tuple[int, RunTask]] = []
    for i, point in enumerate(campaign.points):
        run_dir = out / record.RUNS / point.name
        summary = record.finished_summary(run_dir)
        if summary is not None:
            summary["record"] = str(run_dir)  # summary.json says where it is only in the summary returned
            outcomes.append(RunOutcome(point.name, point.columns, summary=summary, resumed=True))
            continue
        outcomes.append(None)
        vehicle = write_vehicle(point, out / record.VEHICLES)
        scenario = dataclasses.replace(point.scenario, vehicle=str(vehicle))
        try:
            steps = plan(point.bench, scenario, point.scenario_dir).steps or 0
        except HilError as e:
            raise ConfigError(f"{campaign.path}: run {point.name}: {one_line(e)}") from None
        tasks.append((i, RunTask(point.name, run_dir, point.bench, scenario, point.scenario_dir, steps)))
    return outcomes, tasks


@contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, str]]:
    """A Dask Client and what it runs on: a LocalCluster of `workers` single-threaded worker processes
    (default: one per core) made and closed here, or the scheduler at `scheduler` (tcp://HOST:PORT)."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        n = workers or os.cpu_count() or 1
        # processes: a run holds the GIL for its whole loop; the scheduler's HTTP server on a free port, not
        # 8787, which another cluster on the machine may hold
        with (
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
            Client(cluster) as client,
        ):
            yield client, f"a LocalCluster of {n} worker{'s' if n > 1 else ''}"
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise UsageError(f"--scheduler {one_line(scheduler, 100)}: cannot connect: {one_line(e, 200)}") from None
    with client:
        yield client, f"the Dask scheduler at {scheduler}"


def execute(client: Any, tasks: list[RunTask], done: Callable[[int, dict[str, Any]], None]) -> None:
    """Submit every task to the client, call done(index, result) as each finishes (in the order they finish);
    a task lost with its worker (KilledWorker after Dask's retries) is that run's error."""
    from distributed import as_completed

    batch = uuid.uuid4().hex[:8]  # keys unique on a scheduler that outlives this campaign
    # the longest first: with runs of unequal length that ends the campaign soonest (priority: higher first)
    futures = {
        client.submit(run_task, task, key=f"hil-run-{task.name}-{batch}", pure=False, priority=task.steps): n
        for n, task in enumerate(tasks)
    }
    for future in as_completed(futures):
        try:
            result = future.result()
        except Exception as e:  # a worker that died in the run, or could not unpickle it
            result = {"error": one_line(f"{type(e).__name__}: {e}", 500), "traceback": traceback.format_exc()}
        done(futures[future], result)
        future.release()


@dataclass
class CampaignResult:
    outcomes: list[RunOutcome]
    csv: Path
    parquet: Path
    plot: Path | None

    @property
    def failed(self) -> list[RunOutcome]:
        return [o for o in self.outcomes if o.status != "pass"]


def run_campaign(
    campaign: Campaign,
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    started: Callable[[int, int, str], None] | None = None,
    finished: Callable[[RunOutcome], None] | None = None,
) -> CampaignResult:
    """Run the campaign's unfinished runs into out/runs/ and write the results table and plot for all of
    them. started(to_run, resumed, where) is called before the first run, finished(outcome) after each."""
    out = out.resolve()
    with record.campaign_dir(out):
        record.save_campaign_file(campaign.path, out)
        outcomes, pending = prepare(campaign, out)
        resumed = sum(o is not None for o in outcomes)
        if pending:
            local = workers if scheduler is not None else min(workers or os.cpu_count() or 1, len(pending))
            with dask_client(scheduler, local) as (client, where):
                if started:
                    started(len(pending), resumed, where)

                def done(n: int, result: dict[str, Any]) -> None:
                    i, task = pending[n]
                    outcome = outcome_of(task.name, campaign.points[i].columns, result)
                    outcomes[i] = outcome
                    record.write_error(out, outcome)
                    if finished:
                        finished(outcome)

                execute(client, [t for _, t in pending], done)
        elif started:
            started(0, resumed, "nothing (every run is finished)")
        complete = [o for o in outcomes if o is not None]
        assert len(complete) == len(campaign.points)
        columns, table = record.rows(complete, out)
        csv_path, parquet_path = record.write_table(out, columns, table)
        axes = [a.name for a in campaign.axes]
        plot = record.write_plot(out, campaign.name, axes, table)
        return CampaignResult(complete, csv_path, parquet_path, plot)
