#!/usr/bin/env python3
"""Generates replay references with highway-env itself, for avdrl's fidelity tests.

For each random scene it writes <out>/<name>/scenario.pbtxt (avdrl's Scenario), actions.csv, and
states.csv, the trajectory highway-env produces for that scene and action sequence, in the
`avdrl-sim replay --out` format. It needs a highway-env source tree (HIGHWAY_ENV_SRC, the folder
that holds the highway_env package) and numpy; gymnasium is not needed: the script drives
highway-env's Road, Vehicle and IDMVehicle classes with AbstractEnv._simulate's loop.

Usage: highway_env_reference.py --out DIR [--scenes N] [--seed S] [--steps T] [--stride K]

On x86-64 machines with AVX-512, numpy evaluates float64 sin, cos, tan, arctan, arcsin, exp and
power with its own SIMD routines, which differ from the C library's in the last bit. To obtain
references bit-comparable with a C++ build, run with those disabled:
  NPY_DISABLE_CPU_FEATURES="AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"
"""
import argparse
import os
import sys
import types


def import_highway_env(src):
    # highway_env/__init__.py registers gymnasium environments; give it a registry to write into.
    gym = types.ModuleType("gymnasium")
    envs = types.ModuleType("gymnasium.envs")
    reg = types.ModuleType("gymnasium.envs.registration")
    reg.registry = {"highway-v0": None}  # present: registration is skipped
    reg.register = lambda *a, **k: None
    sys.modules.update({"gymnasium": gym, "gymnasium.envs": envs,
                        "gymnasium.envs.registration": reg})
    sys.path.insert(0, src)
    from highway_env import utils
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.kinematics import Vehicle
    return utils, Road, RoadNetwork, IDMVehicle, Vehicle


def random_scene(rng, lanes):
    n = int(rng.integers(20, 51))
    ego_lane = int(rng.integers(0, lanes))
    ego = dict(x=200.0 + rng.uniform(0, 10), y=4.0 * ego_lane + rng.uniform(-0.3, 0.3),
               heading=rng.uniform(-0.02, 0.02), speed=rng.uniform(20, 30))
    npcs = []
    x = ego["x"] - rng.uniform(20, 60)  # a few vehicles start behind the ego
    for _ in range(n - 1):
        x += rng.uniform(6, 30) / lanes * 1.6
        lane = int(rng.integers(0, lanes))
        y = 4.0 * lane
        target = lane
        if rng.uniform() < 0.15 and lanes > 1:  # mid lane change
            target = int(min(max(lane + rng.choice([-1, 1]), 0), lanes - 1))
            y += (target - lane) * rng.uniform(0.5, 2.5)
        speed = rng.uniform(18, 28)
        npcs.append(dict(x=x, y=y, heading=rng.uniform(-0.03, 0.03), speed=speed,
                         target_speed=speed + rng.uniform(-2, 3),
                         delta=rng.uniform(3.5, 4.5), timer=rng.uniform(0.01, 1.0),
                         target_lane=target))
    return ego, npcs


def random_actions(rng, steps, aggressive):
    actions = []
    throttle, steer = rng.uniform(-0.2, 0.5), 0.0
    for t in range(steps):
        if t % 10 == 0:
            throttle = rng.uniform(0.5, 1.0) if aggressive else rng.uniform(-0.6, 0.8)
            steer = rng.choice([0.0, 0.0, 0.08, -0.08, 0.2, -0.2])
        elif t % 10 == 3:
            steer = -steer * rng.uniform(0.5, 1.0)
        elif t % 10 == 6:
            steer = 0.0
        actions.append((float(throttle), float(steer)))
    return actions


def write_scenario(path, lanes, ego, npcs, npc_collisions):
    with open(path, "w") as f:
        f.write(f"lanes_count: {lanes}\nsimulation_frequency_hz: 15\npolicy_frequency_hz: 5\n")
        f.write(f"npc_collisions: {'true' if npc_collisions else 'false'}\n")
        f.write("vehicles { role: EGO x_m: %r y_m: %r heading_rad: %r speed_mps: %r }\n"
                % (ego["x"], ego["y"], ego["heading"], ego["speed"]))
        for v in npcs:
            f.write("vehicles { role: IDM x_m: %r y_m: %r heading_rad: %r speed_mps: %r "
                    "target_speed_mps: %r idm_delta: %r lane_change_timer_s: %r target_lane: %d }\n"
                    % (v["x"], v["y"], v["heading"], v["speed"], v["target_speed"], v["delta"],
                       v["timer"], v["target_lane"]))


def simulate(hw, lanes, ego, npcs, actions, npc_collisions, out, stride=1):
    import numpy as np
    utils, Road, RoadNetwork, IDMVehicle, Vehicle = hw
    road = Road(network=RoadNetwork.straight_road_network(lanes, speed_limit=30),
                np_random=np.random.RandomState(0), record_history=False)
    e = Vehicle(road, [ego["x"], ego["y"]], ego["heading"], ego["speed"])
    road.vehicles.append(e)
    for v in npcs:
        n = IDMVehicle(road, [v["x"], v["y"]], v["heading"], v["speed"],
                       target_lane_index=("0", "1", v["target_lane"]),
                       target_speed=v["target_speed"], timer=v["timer"])
        n.DELTA = v["delta"]
        n.check_collisions = npc_collisions
        road.vehicles.append(n)
    sim_f, pol_f = 15, 5
    frames = int(sim_f // pol_f)

    def dump(substep):
        if substep % stride:
            return
        for i, v in enumerate(road.vehicles):
            out.write("%d,%d,%r,%r,%r,%r,%d,%d\n" % (
                substep, i, float(v.position[0]), float(v.position[1]), float(v.heading),
                float(v.speed), v.lane_index[2], 1 if v.crashed else 0))

    out.write("substep,vehicle,x_m,y_m,heading_rad,speed_mps,lane,crashed\n")
    dump(0)
    steps = 0
    for a in actions:
        u = np.clip(np.array(a, dtype=np.float64), -1, 1)
        for _ in range(frames):
            if steps % frames == 0:  # ContinuousAction.act on the first frame only
                e.act({"acceleration": utils.lmap(u[0], [-1, 1], (-5, 5.0)),
                       "steering": utils.lmap(u[1], [-1, 1], (-np.pi / 4, np.pi / 4))})
            road.act()
            road.step(1 / sim_f)
            steps += 1
            dump(steps)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--stride", type=int, default=1,
                    help="write every k-th sub-step only (smaller files)")
    args = ap.parse_args()
    src = os.environ.get("HIGHWAY_ENV_SRC")
    if not src:
        sys.exit("set HIGHWAY_ENV_SRC to the folder holding the highway_env package")
    hw = import_highway_env(src)
    import numpy as np
    rng = np.random.default_rng(args.seed)
    for k in range(args.scenes):
        lanes = 3 if k % 4 != 3 else 4
        npc_collisions = k % 5 != 4
        ego, npcs = random_scene(rng, lanes)
        actions = random_actions(rng, args.steps, aggressive=(k % 3 == 2))
        d = os.path.join(args.out, f"scene{k:02d}")
        os.makedirs(d, exist_ok=True)
        write_scenario(os.path.join(d, "scenario.pbtxt"), lanes, ego, npcs, npc_collisions)
        with open(os.path.join(d, "actions.csv"), "w") as f:
            f.write("throttle,steering\n")
            for a in actions:
                f.write("%r,%r\n" % a)
        with open(os.path.join(d, "states.csv"), "w") as f:
            simulate(hw, lanes, ego, npcs, actions, npc_collisions, f, args.stride)
        print(f"{d}: {len(npcs) + 1} vehicles, {lanes} lanes", file=sys.stderr)


if __name__ == "__main__":
    main()
