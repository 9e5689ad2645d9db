"""``auv-bench sil``: how fast the daemon flies in lock-step software in the loop, and where a tick goes.

The paper scenario is flown by the real daemon process against the plant FMU over the loopback
socketcand hub (:func:`autopilot.sim.sil.run_sil`), in lock step, in these setups:

* ``bridge``: the bridge hosts the hub (the default of ``auv-sim run --loop daemon``), and the
  bridge and the daemon poll up to 2 ms before they block (where there are 2 CPUs);
* ``bridge-nospin``: the same, both block at once;
* ``process``: the hub as its own ``auv-can-hub`` process, spinning as ``bridge``;
* ``bridge-pair``: two ``bridge`` runs at once (two bridges, two daemons on the 2 CPUs), as SIL
  runs side by side on a busy worker: the figures are the first run's, ``runs`` the mean factor
  of the pair. Both sides poll only while that pays and block otherwise
  (:class:`~autopilot.daemon.lockstep_wait.AdaptiveSpin`); with the fixed 2 ms spin of before, two
  runs at once on this busy 2-CPU machine each flew at 0.99x real time, now 7.7x (medians,
  docs/guides/sil.md).

Runs of the setups are interleaved (so a burst of load on this shared machine hits them alike)
and each figure is the median over ``--repeat`` runs: the real-time factor (simulated time /
wall time), and per tick (medians over the ticks of a run) ``tick_ms`` (wall time of one tick),
``wait_ms`` (the bridge starts sending nav -> it has the decoded commands: nav encoding,
transport, the daemon, command decoding), ``bridge_ms`` (the rest of the tick: commands applied
through the actuator layout, plant step, fault schedule) and ``daemon_exec_ms`` (the daemon's
iteration once the nav group is in: pilot, command encoding and send, flight log, status).

The tick is then split: ``compute_ms`` (one pilot tick with no I/O: guidance, controller,
allocation, on the same scenario, measured in this process), ``encoding_ms`` (nav + command
groups encoded and decoded, :func:`~.can.bench_codec`), ``bridge_other_ms`` (``bridge_ms``
above) and ``transport_ms``, the rest of ``tick_ms`` (sockets, the hub's forwarding, process
wake-ups, Python's per-frame work around the codec, the daemon's bookkeeping before its send).

``--json``: one object with ``setups`` (per setup: ``realtime_factor``, ``tick_ms``, ``wait_ms``,
``bridge_ms``, ``daemon_exec_ms``, ``spun_fraction``: the bridge's waits that polled before blocking,
``runs``), ``split`` (``tick_ms``, ``compute_ms``,
``encoding_ms``, ``bridge_other_ms``, ``transport_ms``), ``pair_ratio`` (``bridge-pair`` over
``bridge``, with both), ``target_met`` (the ``bridge`` setup at
least 20x) and ``machine``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from .machine import machine_info, machine_line

SETUPS = {
    "bridge": {"hub_mode": "bridge", "lockstep_spin_s": None},
    "bridge-nospin": {"hub_mode": "bridge", "lockstep_spin_s": 0.0},
    "process": {"hub_mode": "process", "lockstep_spin_s": None},
    "bridge-pair": {"hub_mode": "bridge", "lockstep_spin_s": None},
}
PAIRED = {"bridge-pair"}  #: setups flown as two runs at once
TARGET_RTF = 20.0


def run_setup(setup: str, duration_s: float) -> dict:
    """One run of ``setup`` (a paired setup: two at once, each in its own process)."""
    if setup not in PAIRED:
        return run_once(setup, duration_s)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        first, second = pool.map(run_once, [setup] * 2, [duration_s] * 2)
    return first | {"realtime_factor": (first["realtime_factor"] + second["realtime_factor"]) / 2}


def run_once(setup: str, duration_s: float) -> dict:
    """One lock-step paper run in ``setup``; the figures of the module docstring."""
    from autopilot.sim.sil import run_sil

    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "loop.json"
        res = run_sil(scenario="paper", out=Path(tmp) / "run", duration=duration_s, plot=False,
                      daemon_args=("--stats-out", str(stats), "--log-level", "WARNING"), **SETUPS[setup])
        daemon = json.loads(stats.read_text())
    return {"realtime_factor": res.summary["realtime_factor"], **{k: res.timing[k] for k in
            ("tick_ms", "wait_ms", "bridge_ms", "spun_fraction")}, "daemon_exec_ms": daemon["exec_p50_ms"]}


def pilot_compute_ms(ticks: int = 3000) -> float:
    """Median wall time [ms] of one pilot tick on the paper scenario, closed loop, no I/O."""
    from autopilot.core.allocation import achieved_tau
    from autopilot.core.dynamics import PythonPlant
    from autopilot.daemon.config import load_config
    from autopilot.daemon.pilot import GroundInputs, Pilot, Request
    from autopilot.sim.scenarios import get_scenario

    cfg = dataclasses.replace(load_config(), reference_scenario="paper")
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, get_scenario("paper").vehicle_initial_state)
    inputs, dt, times = GroundInputs(), 1.0 / cfg.loop.rate_hz, []
    for k in range(ticks):
        requests = [Request("arm"), Request("start")] if k == 0 else ()
        t0 = time.perf_counter()
        out = pilot.tick(k * dt, plant.state, 0.0, inputs, requests)
        times.append(time.perf_counter() - t0)
        plant.set_inputs(achieved_tau(cfg.actuators, out.thrusts, out.fins, u=plant.state[5]))
        plant.step(dt)
    return statistics.median(times[1:]) * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-bench sil", description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per setup (default 3)")
    ap.add_argument("--setups", default=",".join(SETUPS), help=f"comma-separated subset of {', '.join(SETUPS)}")
    args = ap.parse_args(argv if argv is not None else sys.argv[1:])
    setups = [s for s in args.setups.split(",") if s]
    for s in setups:
        if s not in SETUPS:
            ap.error(f"unknown setup {s!r} (one of {', '.join(SETUPS)})")

    runs: dict[str, list[dict]] = {s: [] for s in setups}
    for _ in range(args.repeat):
        for s in setups:  # interleaved
            runs[s].append(run_setup(s, args.duration))
    result: dict = {"duration_s": args.duration, "repeat": args.repeat, "setups": {}, "machine": machine_info()}
    for s, rs in runs.items():
        med = {k: statistics.median(r[k] for r in rs) for k in rs[0]}
        result["setups"][s] = med | {"runs": [r["realtime_factor"] for r in rs]}

    from .can import bench_codec

    codec = bench_codec(1000)
    encoding_ms = (codec["nav"]["total_us"] + codec["cmd"]["total_us"]) / 1e3
    compute_ms = pilot_compute_ms()
    base = result["setups"].get("bridge") or next(iter(result["setups"].values()))
    result["split"] = {"tick_ms": base["tick_ms"], "compute_ms": compute_ms, "encoding_ms": encoding_ms,
                       "bridge_other_ms": base["bridge_ms"],
                       "transport_ms": max(base["tick_ms"] - compute_ms - encoding_ms - base["bridge_ms"], 0.0)}
    sets = result["setups"]
    if "bridge" in sets and "bridge-pair" in sets:  # each run's speed with a second one beside it
        result["pair_ratio"] = sets["bridge-pair"]["realtime_factor"] / sets["bridge"]["realtime_factor"]
    result["target_met"] = ("bridge" in result["setups"]
                            and result["setups"]["bridge"]["realtime_factor"] >= TARGET_RTF)
    if args.json:
        print(json.dumps(result))
        return 0
    _print_table(result)
    return 0


def _print_table(result: dict) -> None:
    print(f"SIL lock-step benchmark -- {machine_line()}")
    print(f"paper scenario, {result['duration_s']:g} s simulated at 100 Hz per run, {result['repeat']} runs per "
          f"setup (interleaved), medians")
    print(f"  {'setup':<15}{'rtf':>7}{'tick_ms':>9}{'wait_ms':>9}{'bridge_ms':>11}{'daemon_exec_ms':>16}{'spun':>6}"
          "  runs (rtf)")
    for s, r in result["setups"].items():
        runs = " ".join(f"{v:.1f}" for v in r["runs"])
        print(f"  {s:<15}{r['realtime_factor']:>7.1f}{r['tick_ms']:>9.3f}{r['wait_ms']:>9.3f}{r['bridge_ms']:>11.3f}"
              f"{r['daemon_exec_ms']:>16.3f}{r['spun_fraction']:>6.0%}  {runs}")
    sp = result["split"]
    print("\nwhere one tick goes (setup 'bridge'):")
    print(f"  compute   pilot tick, no I/O (guidance, controller, allocation)   {sp['compute_ms']:.3f} ms")
    print(f"  encoding  nav + cmd groups, encode + decode                       {sp['encoding_ms']:.3f} ms")
    print(f"  bridge    commands applied, plant FMU step, fault schedule        {sp['bridge_other_ms']:.3f} ms")
    print(f"  transport the rest: sockets, hub, wake-ups, per-frame Python      {sp['transport_ms']:.3f} ms")
    print(f"  tick                                                              {sp['tick_ms']:.3f} ms")
    if "pair_ratio" in result:
        print(f"\nwith a second SIL beside it each run flies at {result['pair_ratio']:.2f}x its speed alone")
    if "bridge" in result["setups"]:
        verdict = "met" if result["target_met"] else "NOT met"
        print(f"\ntarget >= {TARGET_RTF:g}x real time (setup 'bridge'): {verdict}")


if __name__ == "__main__":
    sys.exit(main())
