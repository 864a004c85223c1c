"""Micro-benchmarks behind ``make bench``: prints a table and writes ``reports/metrics/bench.json``.

Every number is the median over repeats of the mean time of a batch of calls, in microseconds, on one
core (torch and BLAS limited to one thread) so that numbers compare across machines with more cores.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import platform
import time
from collections.abc import Callable

from gptd3.core.numerics import machine, pin

pin()  # the pipeline's code paths and one thread each, before numpy and torch load

import numpy as np  # noqa: E402
import torch  # noqa: E402

from gptd3.agents import parts  # noqa: E402
from gptd3.agents.parts import kinematic_plant, rig  # noqa: E402
from gptd3.agents.trackers import PolicyController, ResidualController  # noqa: E402
from gptd3.core.config import Config, PlantChange, load_config  # noqa: E402
from gptd3.core.io import write_json  # noqa: E402
from gptd3.core.paths import Paths  # noqa: E402
from gptd3.envs.tracking import TrackingEnv  # noqa: E402
from gptd3.evaluation import adapt  # noqa: E402
from gptd3.evaluation import tracking_rollouts as tracking  # noqa: E402
from gptd3.evaluation.generalisation import GRID_BLOCK, grid_starts  # noqa: E402
from gptd3.models import gp  # noqa: E402
from gptd3.models.predictor import FastGPPredictor  # noqa: E402
from gptd3.rl.batched import SeedBatch  # noqa: E402
from gptd3.rl.policies import DualPathTD3Policy  # noqa: E402
from gptd3.rl.train import TrainJob, build_model  # noqa: E402
from gptd3.robot import data, physics  # noqa: E402

log = logging.getLogger(__name__)
BATCH_SIZES = (1, 10, 20)
"""Seeds per batch at which ``make bench`` times the batched learner."""
BENCHMARKS = (
    "gp_predict_us_fast",
    "gp_predict_us_gpytorch",
    "gp_predict_us_fast_state_aware",
    "gp_planning_us_static",
    "gp_planning_us_state_aware",
    "plant_step_us_kinematic",
    "plant_step_us_mujoco",
    "env_step_us_gp",
    "env_step_us_mujoco",
    "env_step_us_kinematic",
    "train_steps_per_s_sb3",
    *(f"train_{m}_batched_S{S}{x}" for S in BATCH_SIZES for m, x in (("steps_per_s", ""), ("speedup", "_over_sb3"))),
    *(f"train_gflops_batched_S{S}" for S in BATCH_SIZES),
    "core_peak_gflops_fp32",
    "decision_us_pid",
    "decision_us_kanayama",
    "decision_us_td3_1",
    "decision_us_td3_residual",
    "decision_us_mppi",
    "eval_episodes_per_s_alone",
    "eval_episodes_per_s_batched",
    "adapt_seconds_n100_m5000",
)
"""Every number ``make bench`` reports (microseconds per call, steps or episodes per second, or seconds)."""


def median_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Median over ``repeat`` runs of the mean wall time of ``number`` calls, in microseconds."""
    fn()  # warm caches
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times) * 1e6)


def _gp_models(cfg: Config, paths: Paths) -> dict[str, gp.FittedGP]:
    if paths.gp_models.is_file():
        return gp.load_models(paths.gp_models)
    log.warning("%s missing: fitting GPs from freshly synthesised data for the benchmark", paths.gp_models)
    models, _ = gp.fit_all(data.synthesize_samples(rig(cfg)), cfg.gp, cfg.stage1.train_robots)
    return models


def _state_aware_models(cfg: Config, paths: Paths) -> dict[str, gp.FittedGP]:
    saved = paths.state_gp_models(cfg.plant.motors, "command_and_twist")
    if saved.is_file():
        return gp.load_models(saved)
    log.warning("%s missing: fitting state-aware GPs from freshly synthesised data for the benchmark", saved)
    gcfg = cfg.gp.model_copy(update={"inputs": "command_and_twist"})
    models, _ = gp.fit_all(data.synthesize_samples(rig(cfg)), gcfg, cfg.stage1.train_robots)
    return models


def bench_state_aware(cfg: Config, paths: Paths, fast: FastGPPredictor, u, idx, n: int, rep: int) -> dict:
    """The state-aware GP's fast predictor (stage 07's GPs of the run's motors) on the same queries as the
    paper's, with a previous twist beside each command; and one MPPI horizon step of each (one robot's
    ``baselines.mppi.samples`` queries through :meth:`~gptd3.models.FastGPPredictor.planning_mean`)."""
    aware = FastGPPredictor(_state_aware_models(cfg, paths), fast.names)
    rng = np.random.default_rng(1)
    twist = np.c_[rng.uniform(-0.25, 0.25, len(u)), rng.uniform(-8.0, 8.0, len(u))]
    q = np.c_[u, twist]
    k = cfg.baselines.mppi.samples
    lim = cfg.data.command_limit_rad_s
    plan_u = rng.uniform(-lim, lim, (k, 2))
    plan_q = np.c_[plan_u, rng.uniform(-0.25, 0.25, k), rng.uniform(-8.0, 8.0, k)]
    return {
        "gp_predict_us_fast_state_aware": median_us(lambda: aware.mean(q, idx), n, rep),
        "gp_planning_us_static": median_us(lambda: fast.planning_mean(plan_u, 0), n, rep),
        "gp_planning_us_state_aware": median_us(lambda: aware.planning_mean(plan_q, 0), n, rep),
    }


def bench_foundation(cfg: Config, paths: Paths, quick: bool = False) -> dict[str, float]:
    """GP prediction (fast vs GPyTorch), one query per training robot (``stage1.train_robots``) with commands
    drawn from the data's command square; one control step of the whole team on the kinematic true plant
    and on the MuJoCo physics plant (nominal robots, :func:`gptd3.robot.physics.step_cost_us`)."""
    n, rep = (50, 5) if quick else (500, 30)
    robots = tuple(cfg.stage1.train_robots)
    models = _gp_models(cfg, paths)
    fast = FastGPPredictor(models, robots)
    idx = fast.index(robots)
    rng = np.random.default_rng(0)
    lim = cfg.data.command_limit_rad_s
    u = rng.uniform(-lim, lim, (len(robots), 2))
    out = {"gp_predict_us_fast": median_us(lambda: fast.mean(u, idx), n, rep)}

    for m in models.values():  # eval mode once, so the timed calls reuse GPyTorch's prediction cache
        m.model.eval()
        m.likelihood.eval()

    def gpytorch_predict():  # the same work as fast.mean: posterior means, variances skipped
        for j, name in enumerate(robots):
            models[name].predict_mean(u[j : j + 1])

    out["gp_predict_us_gpytorch"] = median_us(gpytorch_predict, max(n // 20, 5), rep)
    out.update(bench_state_aware(cfg, paths, fast, u, idx, n, rep))
    # one control step (control_every physics steps) of the whole team, kinematic and physics plants
    team = cfg.robot_names
    plant = kinematic_plant(cfg, team)
    pose = np.zeros((len(team), 3))
    u_team = rng.uniform(-lim, lim, (len(team), 2))
    ce, dt = cfg.scenario.control_every, cfg.scenario.dt_s
    out["plant_step_us_kinematic"] = median_us(lambda: plant.step(pose, u_team, ce, dt, rng), n, rep)
    # the median of several short runs: one long run is at the mercy of the machine's moment (the same
    # command has measured 3.4 to 6.1 ms on this machine within an hour)
    steps, runs = (20, 1) if quick else (40, 7)
    costs = [physics.step_cost_us(n_robots=len(team), control_steps=steps, seed=k) for k in range(runs)]
    out["plant_step_us_mujoco"] = float(np.median(costs))
    return out


def bench_stage1(cfg: Config, paths: Paths, quick: bool = False) -> dict[str, float]:
    """One control step of TrackingEnv on each backend, one decision of each controller, and TD3_1 learning
    steps per second on each learner."""
    n, rep = (30, 3) if quick else (300, 20)
    models = _gp_models(cfg, paths)
    robots = list(cfg.stage1.train_robots)
    predictor = FastGPPredictor(models, robots)
    out = {}
    action = np.array([0.4, 0.1], dtype=np.float32)
    for backend in ("gp", "mujoco", "kinematic"):
        names = robots[:1] if backend == "mujoco" else robots  # a physics scene drives all of its robots
        env = parts.tracking_env(cfg, parts.dynamics(backend, cfg, names, predictor), names)
        env.reset(seed=0)

        def step(env=env):
            _, _, _, truncated, _ = env.step(action)
            if truncated:
                env.reset()

        out[f"env_step_us_{backend}"] = median_us(step, n, rep)
    env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots)

    hp = cfg.stage1.td3
    job = TrainJob(
        name="bench",
        algo="td3",
        seed=0,
        total_steps=0,
        checkpoint_every=1,
        env_factory=None,
        policy=DualPathTD3Policy,
        hp=hp,
        out_dir=paths.root,
        ckpt_dir=paths.root,
    )
    model = build_model(job, env)
    out.update(bench_decisions(cfg, env, predictor, model, quick))
    out.update(bench_evaluation(cfg, predictor, model, quick))
    out.update(
        bench_learners(
            job, lambda: parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots), quick
        )
    )
    out["adapt_seconds_n100_m5000"] = bench_adaptation(cfg, paths, models, model, quick)
    return out


def bench_learners(job: TrainJob, make_env: Callable[[], TrackingEnv], quick: bool = False) -> dict[str, float]:
    """Learning steps per second of the TD3_1 job on SB3's TD3 and on the batched learner at S = 1, 10 and 20
    seeds (summed over the seeds), in the same run, and the arithmetic rate of the batched updates.

    Rounds of the learners alternate, each past the random-action warm-up so that every step trains; each
    number is its learner's median round and the ratios are of the medians. The GFLOP/s count the
    floating-point operations of the TD3 updates alone (:func:`td3_update_flops`) over the whole step's time,
    against :func:`peak_gflops`.
    """
    steps, rounds = (60, 1) if quick else (600, 3)
    sizes = BATCH_SIZES
    job = dataclasses.replace(job, env_factory=make_env)
    sb3 = build_model(dataclasses.replace(job, backend="sb3"), make_env())
    sb3.learn(job.hp.learning_starts + 200)
    learners: dict[str, SeedBatch] = {}
    for S in sizes:
        b = SeedBatch([dataclasses.replace(job, name=f"bench_s{s}", seed=s) for s in range(S)])
        b.start(seeded=True)
        for _ in range(job.hp.learning_starts + 200):
            b.learn_step()
        learners[f"S{S}"] = b
    rates: dict[str, list[float]] = {"sb3": [], **{k: [] for k in learners}}
    for _ in range(rounds):
        t0 = time.perf_counter()
        sb3.learn(steps, reset_num_timesteps=False)
        rates["sb3"].append(steps / (time.perf_counter() - t0))
        for k, b in learners.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                b.learn_step()
            rates[k].append(steps * b.S / (time.perf_counter() - t0))
    med = {k: float(np.median(v)) for k, v in rates.items()}
    flops = td3_update_flops(next(iter(learners.values())))
    out = {"train_steps_per_s_sb3": med["sb3"]}
    for k in learners:
        out[f"train_steps_per_s_batched_{k}"] = med[k]
        out[f"train_speedup_batched_{k}_over_sb3"] = med[k] / med["sb3"]
        out[f"train_gflops_batched_{k}"] = med[k] * flops / 1e9
    out["core_peak_gflops_fp32"] = peak_gflops()
    return out


def td3_update_flops(batch: SeedBatch) -> float:
    """Floating-point operations of one seed's TD3 update (multiply-adds count two; element-wise work is left
    out): the target actor and critics forward, the critics forward and backward (weights and inputs), and on
    every ``policy_delay``-th update the actor forward and backward through the first critic."""

    def mlp(stack, rows: int, per_path: bool = False) -> float:
        macs = 0
        for layer in range(stack.n_layers):
            _, shape = stack.slots[layer, "w"]
            p, fan_in, fan_out = shape
            macs += (1 if per_path else p) * fan_in * fan_out
        return 2.0 * rows * macs

    B = batch.batch_size
    target = mlp(batch.actor_t, B) + mlp(batch.critic_t, B)
    critic = 3 * mlp(batch.critic, B)  # forward, weight and input gradients
    actor = 3 * mlp(batch.actor, B) + 2 * mlp(batch.critic, B, per_path=True)
    return target + critic + actor / batch.policy_delay


def peak_gflops() -> float:
    """One core's fp32 peak, estimated: its clock (``cpu MHz`` in ``/proc/cpuinfo``, the current one) times
    32 operations per cycle (two 8-float FMA units, as on AVX2 cores since Haswell and Zen 2). NaN where
    ``/proc/cpuinfo`` gives no clock."""
    try:
        mhz = [float(line.split(":")[1]) for line in open("/proc/cpuinfo") if line.startswith("cpu MHz")]
    except OSError:
        mhz = []
    return max(mhz) * 32 / 1000 if mhz else float("nan")


def bench_adaptation(cfg: Config, paths: Paths, models: dict, model, quick: bool = False) -> float:
    """Wall seconds of one adaptation of stage 06 on one core: both warm refits of the evaluation robot's GP
    on N = 100 new samples of the weak-motor robot, then M = 5000 fine-tuning steps of a TD3_1 (``model``;
    the cost does not depend on its weights) in the refitted GP. Collecting the samples is not timed."""
    n, m = (20, 200) if quick else (100, 5000)
    robot = cfg.stage1.eval_robot
    weak = PlantChange(motor_strength=(0.7, 1.0))
    new = data.robot_samples(rig(cfg), robot, np.random.default_rng(0), n, weak)
    old = data.robot_samples(rig(cfg), robot, np.random.default_rng(1), cfg.adapt.keep_old)
    t0 = time.perf_counter()
    refits = adapt.refit_candidates(cfg, models[robot], old, new)
    predictor = FastGPPredictor({robot: refits["windowed"]})

    def make_env():
        return parts.tracking_env(cfg, parts.dynamics("gp", cfg, [robot], predictor), [robot])

    for _ in adapt.finetune([model], make_env, [m], cfg, [0]):
        pass
    return time.perf_counter() - t0


def _controllers(cfg: Config, predictor: FastGPPredictor, model) -> dict:
    """PID, Kanayama, TD3_1 (the actor of ``model``, whose cost does not depend on its weights), the
    residual TD3_1 (the same actor on Kanayama) and GP-MPPI."""
    return {
        "pid": parts.pid(cfg),
        "kanayama": parts.kanayama(cfg),
        "td3_1": PolicyController(model, "td3_1"),
        "td3_residual": ResidualController(model, "td3_residual", cfg),
        "mppi": parts.mppi(cfg, predictor),
    }


def bench_evaluation(cfg: Config, predictor: FastGPPredictor, model, quick: bool = False) -> dict[str, float]:
    """Evaluated episodes per second on the GP backend, one block of the generalisation grid (10 start
    poses around the figure-eight, every controller of :func:`_controllers`): one episode at a time
    (:func:`~gptd3.evaluation.tracking_rollouts.rollout`) and batched
    (:func:`~gptd3.evaluation.tracking_rollouts.evaluate`, one batch per controller)."""
    ctrls = {name: {name: c} for name, c in _controllers(cfg, predictor, model).items()}
    starts = grid_starts(cfg)[: 2 if quick else GRID_BLOCK]
    robot, path = cfg.stage1.eval_robot, "figure_eight"
    n = len(starts) * len(ctrls)
    t0 = time.perf_counter()
    for start in starts:
        env = parts.tracking_env(
            cfg, parts.dynamics("gp", cfg, [robot], predictor), [robot], path=path, start=start, record=True
        )
        for runs in ctrls.values():
            for c in runs.values():
                tracking.rollout(env, c, seed=tracking.NOISE_SEED)
    alone = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    rows = tracking.evaluate(cfg, ctrls, predictor, starts=starts, backends=("gp",), path=path, keep_traces=False)
    batched = len(rows) / (time.perf_counter() - t0)
    return {"eval_episodes_per_s_alone": alone, "eval_episodes_per_s_batched": batched}


def bench_decisions(cfg: Config, env, predictor: FastGPPredictor, model, quick: bool = False) -> dict[str, float]:
    """One control decision of each stage-1 controller (:func:`_controllers`) on observations along a
    GP-model episode."""
    ctrls = _controllers(cfg, predictor, model)
    obs, info = env.reset(seed=1, options={"robot": cfg.stage1.eval_robot})
    seen = []
    for _ in range(20):  # a few real (observation, info) pairs to decide on
        seen.append((obs, info))
        obs, _, _, _, info = env.step(ctrls["kanayama"].act(obs, info))
    out = {}
    for name, ctrl in ctrls.items():
        it = iter(range(10**9))
        n, rep = (3, 2) if quick else ((20, 5) if name == "mppi" else (300, 10))
        out[f"decision_us_{name}"] = median_us(lambda c=ctrl, it=it: c.act(*seen[next(it) % len(seen)]), n, rep)
    return out


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--root", default=".")
    ap.add_argument("--quick", action="store_true", help="few repeats (a smoke check, not a measurement)")
    ap.add_argument("--out", default=None, help="JSON path (default reports/metrics/bench.json)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(1)
    cfg = load_config(args.params, "default")
    paths = Paths(args.root)
    results = bench_foundation(cfg, paths, args.quick)
    results.update(bench_stage1(cfg, paths, args.quick))
    assert set(results) == set(BENCHMARKS), sorted(set(results) ^ set(BENCHMARKS))
    width = max(map(len, results))
    print(f"{'benchmark':<{width}}  {'median':>12}")
    for k, v in results.items():
        unit = "episodes/s" if k.startswith("eval_episodes_per_s") else ("steps/s" if "_per_s" in k else "us")
        unit = "s" if "_seconds_" in k else ("x" if "_speedup_" in k else unit)
        unit = "GFLOP/s" if "gflops" in k else unit
        print(f"{k:<{width}}  {v:>12.1f} {unit}")
    payload = dict(results)
    payload["machine"] = {
        **machine(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": 1,
    }
    write_json(args.out or paths.metric("bench"), payload)
    return results


if __name__ == "__main__":
    main()
