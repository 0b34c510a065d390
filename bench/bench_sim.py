"""GridHome throughput: dynamics steps/s, env steps/s (with observation), expert planning time.

Run: ``.venv/bin/python bench/bench_sim.py [--steps N] [--episodes N]``. Single process, one core.
The scene is a generated kitchen of 20x20 cells (walls included); the action stream is random
(80% navigation, 20% interactions on random objects, most of which fail as out of reach), with
the state reset whenever the episode ends. Caches warm up during a short untimed prelude.
Each figure is given per wall-clock second and per CPU second of this process
(``time.process_time``); the second is the fairer one-core figure on a shared machine.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time

from thinkbot.sim.dynamics import INTERACT_KINDS, NAV_KINDS, LowAction, episode_over, step
from thinkbot.sim.env import EnvParams, GridHomeEnv
from thinkbot.sim.expert import expert_plan
from thinkbot.sim.perception import observe
from thinkbot.sim.splits import Episode, make_episode


def kitchen_20x20() -> Episode:
    """The first train kitchen episode whose room is 20x20 cells."""
    for i in range(2000):
        ep = make_episode("train", i)
        sc = ep.state.scene
        if sc.room_type == "kitchen" and (sc.width, sc.height) == (20, 20):
            return ep
    raise RuntimeError("no 20x20 kitchen among the first 2000 train episodes")


def actions(ep: Episode, n: int, seed: int = 0) -> list[LowAction]:
    rng = random.Random(seed)
    ids = [o.id for o in ep.state.objects]
    out = []
    for _ in range(n):
        if rng.random() < 0.8:
            out.append(LowAction(rng.choice(NAV_KINDS)))
        else:
            out.append(LowAction(rng.choice(INTERACT_KINDS), rng.choice(ids)))
    return out


def _rates(n: int, wall0: float, cpu0: float) -> tuple[float, float]:
    return n / (time.perf_counter() - wall0), n / (time.process_time() - cpu0)


def bench_dynamics(ep: Episode, acts: list[LowAction], with_obs: bool) -> tuple[float, float]:
    s = ep.state
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for a in acts:
        if episode_over(s):
            s = ep.state
        s, _ = step(s, a)
        if with_obs:
            observe(s)
    return _rates(len(acts), wall0, cpu0)


def bench_env(ep: Episode, acts: list[LowAction]) -> tuple[float, float]:
    env = GridHomeEnv(EnvParams())
    env.reset(options={"episode": ep})
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset(options={"episode": ep})
    return _rates(len(acts), wall0, cpu0)


def _fmt(rates: tuple[float, float]) -> str:
    return f"{rates[0]:>10,.0f} steps/s wall, {rates[1]:>10,.0f} steps/CPU-s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args()
    ep = kitchen_20x20()
    acts = actions(ep, args.steps)
    bench_dynamics(ep, actions(ep, 20_000, seed=1), True)  # warm the visibility caches
    bench_env(ep, actions(ep, 5_000, seed=2))
    print(
        f"scene {ep.state.scene.scene_id} ({ep.state.scene.width}x{ep.state.scene.height}), "
        f"{len(ep.state.objects)} objects, {args.steps} random actions"
    )
    print(f"dynamics only          : {_fmt(bench_dynamics(ep, acts, False))}")
    print(f"dynamics + observe     : {_fmt(bench_dynamics(ep, acts, True))}")
    print(f"GridHomeEnv.step (obs) : {_fmt(bench_env(ep, acts))}")
    times, lens = [], []
    for i in range(args.episodes):
        e = make_episode("valid_seen", i)
        t0 = time.perf_counter()
        plan = expert_plan(e.state, e.task)
        times.append(time.perf_counter() - t0)
        lens.append(len(plan.low_actions))
    print(
        f"expert planning        : {1000 * statistics.mean(times):.2f} ms/task mean, "
        f"{1000 * max(times):.2f} ms max over {args.episodes} valid_seen tasks "
        f"(mean expert length {statistics.mean(lens):.1f} actions)"
    )
    t0 = time.perf_counter()
    for i in range(args.episodes):
        make_episode("valid_seen", 10_000 + i)
    print(
        f"episode generation     : "
        f"{1000 * (time.perf_counter() - t0) / args.episodes:.2f} ms/episode "
        "(layout, placement, expert, instructions; layouts cached)"
    )


if __name__ == "__main__":
    main()
