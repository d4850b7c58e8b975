"""The mismatch experiment, three ways: what identifying the plant buys the controllers.

The plant is the test plant ``tests/third_party/quadrotor_mismatch.py``
(inertias 30 % above Table 2, actuator lag 0.03 s instead of 0.02 s), built
with pythonfmu and run through its plant map. RMCMPC, MCMPC and ISMC control
it for 30 s in conditions 1 and 2, seed 0, at the defaults (``paper-fit``:
sigma 0.01 N m, 3 iterations, P = 500, H = 100), with the controllers' model

* ``nominal``: Table 2's vehicle, the default ``rigid6`` model (what a user
  gets without identification);
* ``identified``: what ``cosim identify`` fits to the plant (``lagged9``
  with the fitted J_xx, J_yy, J_zz, T_a; ISMC takes the fitted inertias);
* ``true``: the plant's own values, ``lagged9``;
* ``identified-rigid6`` (last, separates model structure from values): the
  fitted inertias in the default ``rigid6`` model (``cosim identify --model
  rigid6``).

Each run is saved under ``OUT/runs/<way>-<controller>-c<condition>/`` and
skipped when it is already there, so the script can be stopped and resumed;
the table printed at the end (and written to ``OUT/table.md``) holds the
finished runs. Needs the test extra (pythonfmu)::

    python examples/mismatch_three_ways.py [OUT]      # default results/mismatch_three_ways
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from third_party.fmus import MAPS, build_plant  # noqa: E402

from cosim.master import run_closed_loop  # noqa: E402
from cosim.plant.fmu import FmuPlant  # noqa: E402
from cosim.plant.identify import identify, write_model  # noqa: E402
from cosim.plant.maps import PlantMap  # noqa: E402
from cosim.results import save_result  # noqa: E402
from cosim.scenario import condition  # noqa: E402
from rmcmpc.baselines.ismc import ISMC, ISMCConfig  # noqa: E402
from rmcmpc.config import MCMPCConfig, RMCMPCConfig, apply_preset  # noqa: E402
from rmcmpc.mcmpc import MCMPC  # noqa: E402
from rmcmpc.models import QuadrotorParams  # noqa: E402
from rmcmpc.rmcmpc import RMCMPC  # noqa: E402

TRUE = QuadrotorParams(J_xx=0.013, J_yy=0.0143, J_zz=0.0195, T_a=0.03)
"""The mismatch plant's own values (tests/third_party/quadrotor_mismatch.py)."""
CONDITIONS = (1, 2)
CONTROLLERS = ("rmcmpc", "mcmpc", "ismc")
DURATION, SEED = 30.0, 0


def make(name: str, model: str, params: QuadrotorParams):  # noqa: ANN201
    """Controller ``name`` at the defaults with prediction ``model`` and ``params``."""
    if name == "ismc":
        return ISMC(ISMCConfig(params=params))  # rigid6 by construction; T_a unused
    cls, ctrl = (RMCMPCConfig, RMCMPC) if name == "rmcmpc" else (MCMPCConfig, MCMPC)
    return ctrl(apply_preset(cls(model=model, params=params, seed=SEED), "paper-fit"))


def summarise(result) -> dict[str, object]:  # noqa: ANN001
    """Indices (per-step, rad), peak |u| and the steady mean |angle| over 20-30 s [deg]."""
    ind = result.indices()
    late = result.t[: result.n_steps] >= 20.0
    err = np.degrees(np.abs(result.outputs[: result.n_steps, :3][late]))
    return {
        "complete": result.complete, "error": result.error,
        "diverged": result.divergence(),
        "ise": ind.ise.tolist(), "itae": ind.itae.tolist(), "iae": ind.iae.tolist(),
        "peak_u": ind.peak_u.tolist(),
        "steady_deg": err.mean(axis=0).tolist() if len(err) else None,
        "wall_s": result.wall_time,
    }


def main(out: Path) -> int:
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    fmu = out / "fmu" / "QuadrotorMismatch.fmu"
    if not fmu.exists():
        fmu = build_plant("mismatch", out / "fmu")
    pm = PlantMap.from_toml(MAPS["mismatch"])
    ident = identify(FmuPlant(fmu, pm), plant_map_path=str(MAPS["mismatch"]))
    write_model(ident, out / "model.toml")
    print(ident.summary(), flush=True)
    fitted = ident.params
    ways = {
        "nominal": ("rigid6", QuadrotorParams()),
        "identified": (ident.name, fitted),
        "true": ("lagged9", TRUE),
        "identified-rigid6": ("rigid6", fitted),
    }
    done: dict[tuple[str, str, int], dict[str, object]] = {}
    for way, (model, params) in ways.items():
        for cond in CONDITIONS:
            for name in CONTROLLERS:
                key = f"{way}-{name}-c{cond}"
                path = runs / key / "summary.json"
                if not path.exists():
                    t0 = time.perf_counter()
                    ctrl = make(name, model, params)
                    result = run_closed_loop(FmuPlant(fmu, pm), ctrl, condition(cond),
                                             duration=DURATION, seed=SEED)
                    save_result(result, runs / key)
                    summary = {"way": way, "model": model if name != "ismc" else "rigid6",
                               "params": dataclasses.asdict(params), **summarise(result)}
                    path.write_text(json.dumps(summary, indent=1))
                    print(f"{key}: {time.perf_counter() - t0:.0f} s", flush=True)
                done[(way, name, cond)] = json.loads(path.read_text())
    table = format_table(done, ways)
    (out / "table.md").write_text(table)
    print(table)
    return 0


def format_table(done: dict, ways: dict) -> str:  # noqa: ANN001
    """Markdown: one row per way x condition x controller, ISE / ITAE / IAE per angle."""
    lines = ["| way | model | cond | controller | ISE phi / theta / psi | ITAE phi / theta / psi "
             "| IAE phi / theta / psi | steady mean abs angle 20-30 s [deg] | peak abs u [N m] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for way in ways:
        for cond in CONDITIONS:
            for name in CONTROLLERS:
                s = done.get((way, name, cond))
                if s is None:
                    continue

                def f(v: list[float], digits: int = 4) -> str:
                    return " / ".join(f"{x:.{digits}g}" for x in v)

                flag = " (DIVERGED)" if s["diverged"] else ""
                flag += "" if s["complete"] else " (incomplete)"
                lines.append(
                    f"| {way} | {s['model']} | {cond} | {name}{flag} | {f(s['ise'])} | "
                    f"{f(s['itae'])} | {f(s['iae'])} | {f(s['steady_deg'], 3)} | "
                    f"{f(s['peak_u'], 3)} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/mismatch_three_ways")))
