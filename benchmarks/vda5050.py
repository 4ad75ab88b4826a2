"""VDA 5050 benchmark (issue 14). Run on demand:

    python benchmarks/vda5050.py [--seeds 10] [--agvs 50] [--schedules 0]

1. Latency: a 50-AGV terminal (4 cranes, 8 blocks) is planned, 50 simulated vehicles
   (``agvplan vda5050 vehicles`` in a separate process) connect to a Mosquitto broker started on
   a free loopback port, and the time from the master's first release step (the plan is ready
   and every vehicle online) until a separate recorder client has received all 50 first orders
   is measured.
2. Demo-01 (openTCS) with 10 vehicles, ``--seeds`` random mission sets (a random start off the
   stations, one station to visit, a final station; 2 s service): makespan of agvplan's
   time-aware plan (prioritized SIPP, travel time = length / speed, tick 0.1 s) against an
   openTCS-like baseline: every vehicle drives its shortest path and points are allocated first
   come, first served (a vehicle holds its point and, while moving, the next one). In both, a
   vehicle leaves the map when it reaches its final station (``park=False``: on Demo-01's one-way
   paths a vehicle parked for ever on a point blocks everybody behind it). The baseline can
   deadlock; then it has no makespan.
3. ``--schedules N`` (instead of 1 and 2): orders from N random schedules (those of the property
   test, every other one without the first-come first-served candidate) validated.
"""

from __future__ import annotations

import argparse
import heapq
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
SHARED = Path(os.environ.get("AGVPLAN_SHARED_DATA", HERE.parents[2] / "shared" / "data"))
os.environ.setdefault("AGVPLAN_SHARED_DATA", str(SHARED))

from agvplan.roadmap import load_opentcs  # noqa: E402
from agvplan.roadmap.fleet import RoadMission, plan_roadmap_fleet  # noqa: E402
from agvplan.roadmap.search import astar_route, timed_graph  # noqa: E402


def demo_missions(rm, seed: int, n: int = 10) -> list[RoadMission]:
    rng = np.random.default_rng(seed)
    stations = sorted(rm.stations)
    busy = {p for s in stations for p in rm.stations[s]}
    free = [x.id for x in rm.nodes if x.id not in busy]
    starts = [free[i] for i in rng.choice(len(free), n, replace=False)]
    finals = [stations[i] for i in rng.choice(len(stations), n, replace=False)]
    return [RoadMission(f"v{k}", starts[k], [stations[int(rng.integers(len(stations)))], finals[k]], [2.0, 0.0])
            for k in range(n)]


def baseline_makespan(rm, missions: list[RoadMission], tick: float, speed: float) -> int | None:
    """Shortest paths + first-come mutual exclusion of points (see the module docstring)."""
    g = timed_graph(rm, speed=speed, tick=tick)
    routes, services = [], []
    for m in missions:
        here, route, serv = rm.index(rm.resolve(m.start)), [], {}
        route.append(here)
        for goal, s in zip(m.goals, m.services, strict=True):
            gi = rm.index(rm.resolve(goal))
            path, _ = astar_route(g, here, gi) or ([here], 0)
            route += path[1:]
            serv[len(route) - 1] = round(s / tick)
            here = gi
        routes.append(route)
        services.append(serv)
    dur = {(u, v): d for u in range(rm.n_nodes) for v, _, d in g.succ[u]}
    holder = {r[0]: k for k, r in enumerate(routes) if len(r) > 1}
    pos = [0] * len(routes)
    ready = [0] * len(routes)  # tick from which the vehicle asks for its next point
    events: list[tuple[int, int]] = []  # (arrival tick, vehicle)
    moving = [False] * len(routes)
    t, finish = 0, [0] * len(routes)
    while True:
        asking = sorted((ready[k], k) for k in range(len(routes))
                        if not moving[k] and pos[k] + 1 < len(routes[k]) and ready[k] <= t)
        for _, k in asking:  # first come, first served
            nxt = routes[k][pos[k] + 1]
            if nxt not in holder:
                holder[nxt] = k
                moving[k] = True
                heapq.heappush(events, (t + dur[(routes[k][pos[k]], nxt)], k))
        if not events:
            if all(pos[k] + 1 >= len(r) for k, r in enumerate(routes)):
                return max(finish)
            waiting = [k for k in range(len(routes)) if pos[k] + 1 < len(routes[k])]
            if all(ready[k] <= t for k in waiting):
                return None  # deadlock: everyone waits for a point someone else holds
            t = min(ready[k] for k in waiting if ready[k] > t)
            continue
        t, k = heapq.heappop(events)
        arrived = [k]
        while events and events[0][0] == t:
            arrived.append(heapq.heappop(events)[1])
        for k in arrived:
            del holder[routes[k][pos[k]]]
            pos[k] += 1
            moving[k] = False
            ready[k] = t + services[k].get(pos[k], 0)
            finish[k] = t
            if pos[k] + 1 == len(routes[k]):
                del holder[routes[k][pos[k]]]  # done: it leaves the map


def demo01(seeds: int, tick: float = 0.1, speed: float = 1.0) -> None:
    rm = load_opentcs(SHARED / "opentcs" / "Demo-01.xml")
    ours, base, ours_ok, base_ok, both = [], [], 0, 0, []
    for seed in range(seeds):
        ms = demo_missions(rm, seed)
        res = plan_roadmap_fleet(rm, ms, tick=tick, speed=speed, park=False)
        b = baseline_makespan(rm, ms, tick, speed)
        mk = res.metrics()["makespan"] if res.solved else None
        ours_ok += mk is not None
        base_ok += b is not None
        if mk is not None:
            ours.append(mk * tick)
        if b is not None:
            base.append(b * tick)
        if mk is not None and b is not None:
            both.append((mk * tick, b * tick))
        print(f"seed {seed}: agvplan {'-' if mk is None else f'{mk * tick:.1f} s'} ({res.method})  "
              f"baseline {'deadlock' if b is None else f'{b * tick:.1f} s'}  "
              f"(planning {res.planning_time_s:.3f} s)")
    print(f"Demo-01, 10 vehicles, {seeds} mission sets: agvplan solved {ours_ok}/{seeds}, "
          f"baseline finished {base_ok}/{seeds}")
    if both:
        o, b = zip(*both, strict=True)
        print(f"where both finished ({len(both)}): mean makespan agvplan {statistics.mean(o):.1f} s, "
              f"baseline {statistics.mean(b):.1f} s")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def latency(n_agvs: int) -> tuple[float, float] | None:
    """One latency run: (ms to build and publish, ms until a separate client has all)."""
    sys.path.insert(0, str(HERE.parents[1] / "tests"))
    from agvplan.vda5050.master import Master, load_target
    from agvplan.vda5050.mqtt import INTERFACE, connect_client
    from test_vda5050_mqtt import Recorder, wait_port

    mosq = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    if not Path(mosq).exists():
        print("latency: mosquitto is not installed, skipped")
        return None
    folder = Path(tempfile.mkdtemp())
    port = free_port()
    result = None
    (folder / "m.conf").write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\n")
    proc = subprocess.Popen([mosq, "-c", str(folder / "m.conf")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(port, proc)
        import agvplan.fleet.terminal as term  # noqa: F401
        from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance

        layout = make_terminal(4, 8, buffer_lanes=3)
        n = min(n_agvs, len(layout.depots))
        import yaml

        from agvplan.fleet.instance import dump_fleet_yaml
        from agvplan.io.movingai import write_movingai_map

        inst = terminal_instance(layout, n, make_tasks(layout, n, np.random.default_rng(1)), stagger=0)
        write_movingai_map(layout.grid, folder / "terminal.map")
        dump_fleet_yaml(inst, folder / "fleet.yaml", "terminal.map")
        data = yaml.safe_load((folder / "fleet.yaml").read_text())
        data["vda5050"] = {"manufacturer": "bench", "cell_size": 4.0, "speed": 2.0}
        (folder / "fleet.yaml").write_text(yaml.safe_dump(data))
        fleet = load_target(folder / "fleet.yaml")
        rec = Recorder(f"mqtt://127.0.0.1:{port}", "bench")
        client = connect_client("bench-master", "127.0.0.1", port)
        t_plan = time.perf_counter()
        master = Master(fleet, client, echo=lambda s: None)
        t_plan = time.perf_counter() - t_plan
        client.on_message = master.on_message
        for name in ("state", "connection"):
            client.subscribe(f"{INTERFACE}/bench/+/{name}", qos=1)
        vehicles = subprocess.Popen(  # the vehicles run in their own process, as real ones would
            [str(Path(sys.executable).with_name("agvplan")), "vda5050", "vehicles", str(folder / "fleet.yaml"),
             "--broker", f"mqtt://127.0.0.1:{port}", "--timeout", "120"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not all(tr.online and tr.state is not None for tr in master.tracks.values()):
            master.pump(0.05)
        t0 = time.perf_counter()
        master.step(time.monotonic())
        t_step = time.perf_counter() - t0
        while sum(1 for t, _ in list(rec.messages) if t.endswith("/order")) < n and time.perf_counter() - t0 < 10:
            time.sleep(0.0005)
        t_all = time.perf_counter() - t0
        print(f"latency: {n} AGVs planned in {t_plan:.3f} s; first orders built and published in "
              f"{t_step * 1000:.1f} ms, all {n} received by a separate client {t_all * 1000:.1f} ms after "
              f"the release step began")
        result = (t_step * 1000, t_all * 1000)
        vehicles.terminate()
        vehicles.wait(10)
        rec.close()
        client.disconnect()
        client.loop_stop()
    finally:
        proc.terminate()
        proc.wait(5)
    return result


def schedules(n: int) -> None:
    sys.path.insert(0, str(HERE.parents[1] / "tests"))
    from agvplan.vda5050.orders import Header, OrderFactory, offline_messages
    from agvplan.vda5050.plan import runs_from_schedule
    from agvplan.vda5050.validate import Validator
    from test_vda5050_orders import random_plan

    count, violations = 0, []
    t0 = time.perf_counter()
    for seed in range(n):
        rm, res = random_plan(seed, 1 + seed % 5, (0.1, 0.5, 1.0)[seed % 3], improve=seed % 2 == 0)
        f = OrderFactory(rm, runs_from_schedule(res.to_dict()), Header("agvplan"), "p", 1.5)
        v = Validator()  # one per schedule: the serial numbers repeat across schedules
        for _, topic, m in offline_messages(f, 0.5):
            v.check(m, topic, f"schedule {seed}")
        count += v.count
        violations += v.violations
    print(f"{n} random schedules: {count} messages, {len(violations)} violations "
          f"({time.perf_counter() - t0:.1f} s)")
    for line in violations[:5]:
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--agvs", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=5, help="latency runs")
    ap.add_argument("--schedules", type=int, default=0)
    a = ap.parse_args()
    if a.schedules:
        schedules(a.schedules)
        return
    runs = [r for r in (latency(a.agvs) for _ in range(a.repeat)) if r is not None]
    if runs:
        pub, got = zip(*runs, strict=True)
        print(f"latency over {len(runs)} runs: published median {statistics.median(pub):.1f} ms "
              f"(max {max(pub):.1f}), received median {statistics.median(got):.1f} ms (max {max(got):.1f})")
    demo01(a.seeds)


if __name__ == "__main__":
    main()
