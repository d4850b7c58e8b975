"""An interrupted table or campaign keeps the runs that finished while it shut down."""

from __future__ import annotations

import time
from pathlib import Path

from cosim.campaign.executor import execute_runs
from cosim.campaign.grid import CampaignRun
from cosim.campaign.store import RunOutcome, run_status
from cosim.experiment import RunSpec


def test_runs_finished_during_shutdown_are_counted(
    quadrotor_fmu: Path, tmp_path: Path, scheduler: str
) -> None:
    runs = [CampaignRun(f"c{c}-lqr-s0", RunSpec(controller="lqr", condition=c,
                                                plant=str(quadrotor_fmu), duration=0.1,
                                                figure=False))
            for c in (1, 2)]
    root = tmp_path / "runs"
    seen: list[str] = []

    def ctrl_c_after_the_first(o: RunOutcome) -> None:
        # the Ctrl-C lands while the other run is finishing on its worker
        seen.append(o.run_id)
        other = next(r for r in runs if r.run_id != o.run_id)
        t0 = time.monotonic()
        while run_status(root / other.run_id) != "done":
            assert time.monotonic() - t0 < 120
            time.sleep(0.05)
        raise KeyboardInterrupt

    result = execute_runs(runs, root, scheduler=scheduler, progress=False,
                          on_outcome=ctrl_c_after_the_first)
    assert result.interrupted and len(seen) == 1
    assert sorted(r.condition for r in result.records) == [1, 2]  # not "not run"
    assert all(r.complete for r in result.records)
