"""The seed-batched learner (``rl.backend: batched``): S independent TD3 (or DDPG) learners in lockstep.

A lone learner spends most of its time on the fixed cost of each torch call. :class:`SeedBatch` trains the
jobs of one recipe that differ only in their seed together: every network of every seed is one stack of
weights (:mod:`gptd3.rl.stacked`), so one batched product per layer and one Adam step serve all seeds, and
the seeds' tracking environments step as one batch (:mod:`gptd3.envs.seed_batch`). :mod:`gptd3.rl.batch_runs`
trains, checkpoints and resumes batches of jobs.

Each seed keeps everything of its own: its environment, networks, target networks, Adam moments (Adam is
element-wise), replay buffer, exploration noise, episodes and random stream. Only the computation is
shared. The algorithm is stable-baselines3's ``TD3.learn`` with ``train_freq = 1`` and ``gradient_steps = 1``:
uniform random actions before ``learning_starts``, then the actor plus clipped Gaussian noise; after each
step past ``learning_starts`` one update (clipped target-policy noise, the minimum of the target critics,
the critics' summed mean squared errors, a delayed actor update on the first critic, Polyak averaging of
both targets); time-outs are not terminal. DDPG is TD3 with one critic, no delay and no target noise,
as SB3 defines it.

Random streams. SB3 draws indices and noise from global states, which seeds in one process cannot share;
each seed here has its own ``numpy.random.Generator``, so its run is another, equally valid draw than SB3's.
It starts from the weights SB3 initialises for the seed and is saved as an SB3 zip that ``TD3.load`` reads.

Independent of its batch: a seed's model is the same whether it trains alone or with others (a test
trains seeds alone, in pairs and all together and compares every weight).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from gptd3.envs.seed_batch import SeedTrackingEnvs, supported
from gptd3.rl.buffers import SeedBuffers
from gptd3.rl.stacked import Stack, backward, forward
from gptd3.rl.train import (
    TrainJob,
    _as_vec,
    _env_rng_states,
    _set_env_rng_states,
    build_model,
)

ACT_ROWS = 16
"""Rows each observation is repeated to when the actor chooses exploration actions (see ``SeedBatch._actions``)."""
STACKS = ("actor", "actor_t", "critic", "critic_t")


def learner_device(name: str) -> torch.device:
    """``rl.device`` as a torch device; a one-line error where torch cannot use it."""
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("rl.device: cuda, but torch sees no CUDA device (torch.cuda.is_available() is False); set cpu")
    if name not in ("cpu", "cuda"):
        raise ValueError(f"rl.device: expected cpu or cuda, got {name!r}")
    return torch.device(name)


def batch_key(job: TrainJob) -> str:
    """What jobs must share to train in one batch: everything of the recipe but the name and the seed."""
    desc = json.loads(job.description())
    for k in ("name", "seed"):
        desc.pop(k)
    return json.dumps(desc, sort_keys=True)


def batches(jobs: Sequence[TrainJob], max_seeds: int, workers: int) -> list[list[TrainJob]]:
    """The jobs grouped into batches of one recipe, in job order.

    A recipe's seeds are split into the fewest batches of at most ``max_seeds`` (``rl.batch_seeds``), and
    split further while there are fewer batches than ``workers`` and a batch holds more than one seed, so
    that every core has work; the sizes within a recipe differ by at most one.
    """
    groups: dict[str, list[TrainJob]] = {}
    for j in jobs:
        groups.setdefault(batch_key(j), []).append(j)
    counts = {k: -(-len(g) // max_seeds) for k, g in groups.items()}
    while sum(counts.values()) < workers:
        k = max(groups, key=lambda key: len(groups[key]) / counts[key])
        if len(groups[k]) <= counts[k]:
            break
        counts[k] += 1
    return [part for k, g in groups.items() for part in even_parts(g, counts[k])]


def even_parts(items: Sequence, n: int) -> list[list]:
    """``items`` cut into ``n`` consecutive parts whose sizes differ by at most one, the larger ones first."""
    size, extra = divmod(len(items), n)
    out, start = [], 0
    for i in range(n):
        stop = start + size + (i < extra)
        out.append(list(items[start:stop]))
        start = stop
    return out


class SeedBatch:
    """S seeds of one recipe in lockstep (module docstring). ``jobs`` differ only in name and seed."""

    def __init__(self, jobs: Sequence[TrainJob], models: Sequence[Any] | None = None, fast_envs: bool = True) -> None:
        """``models``: trained SB3 models to go on training (one per job: their weights and Adam moments; the
        jobs' ``hp`` decides the rest, e.g. ``learning_starts = 0`` to act with the trained policy at once).
        ``fast_envs``: step the seeds' environments as one batch where they allow it (the same transitions; a
        test turns it off to compare)."""
        keys = {batch_key(j) for j in jobs}
        if len(keys) != 1:
            raise ValueError(f"a seed batch needs jobs of one recipe, got {[j.name for j in jobs]}")
        hp = jobs[0].hp
        if hp.train_freq != 1 or hp.gradient_steps != 1:
            raise ValueError(
                f"rl.backend batched: td3.train_freq and td3.gradient_steps must be 1, got {hp.train_freq} and "
                f"{hp.gradient_steps} (set rl.backend: sb3 for other schedules)"
            )
        self.jobs = list(jobs)
        self.S = len(jobs)
        self.venvs = [_as_vec(j.env_factory()) for j in jobs]
        # one environment per seed, stepped as one batch where the backend allows (gptd3.envs.seed_batch)
        singles = [v.envs[0] for v in self.venvs if isinstance(v, DummyVecEnv) and v.num_envs == 1]
        self.envs = SeedTrackingEnvs(singles) if fast_envs and len(singles) == self.S and supported(singles) else None
        # SB3's own model of each seed: its initial weights, and the model it is validated and saved as
        self.models = (
            list(models)
            if models is not None
            else [
                build_model(dataclasses.replace(j, backend="sb3", device="cpu"), v)
                for j, v in zip(jobs, self.venvs, strict=True)
            ]
        )
        m = self.models[0]
        self.n_envs = self.venvs[0].num_envs
        self.space = m.action_space
        self.low = self.space.low.astype(np.float32)
        self.high = self.space.high.astype(np.float32)
        self.hp = hp
        self.gamma, self.tau, self.batch_size = hp.gamma, hp.tau, hp.batch_size
        self.learning_starts = hp.learning_starts
        self.policy_delay = m.policy_delay
        self.target_noise, self.target_clip = m.target_policy_noise, m.target_noise_clip
        pol = [mm.policy for mm in self.models]
        self.device = learner_device(jobs[0].device)
        self.actor = Stack([p.actor.mu for p in pol], self.device)
        self.actor_t = Stack([p.actor_target.mu for p in pol], self.device)
        self.critic = Stack([p.critic for p in pol], self.device)
        self.critic_t = Stack([p.critic_target for p in pol], self.device)
        self.opt_actor = torch.optim.Adam([self.actor.flat], lr=hp.learning_rate, fused=True)
        self.opt_critic = torch.optim.Adam([self.critic.flat], lr=hp.learning_rate, fused=True)
        if models is not None:
            self._load_moments(pol)
        obs_dim = self.venvs[0].observation_space.shape[0]
        self.buf = SeedBuffers(self.S, hp.buffer_size, self.n_envs, obs_dim, self.low.shape[0])
        self.rngs = [np.random.default_rng([j.seed, 3]) for j in jobs]
        self.num_timesteps = 0
        self.n_updates = 0
        self.curves: list[list] = [[] for _ in jobs]
        self.selections: list[dict] = [{} for _ in jobs]
        self._returns = np.zeros(self.S)
        self.last_obs: np.ndarray | None = None

    def _load_moments(self, policies: Sequence[Any]) -> None:
        """Start the optimisers from the SB3 models' own Adam moments (all seeds have taken as many steps)."""
        for stack, opt, nets in (
            (self.actor, self.opt_actor, [p.actor for p in policies]),
            (self.critic, self.opt_critic, [p.critic for p in policies]),
        ):
            module = [n.mu if stack is self.actor else n for n in nets]
            states = [n.optimizer.state for n in nets]
            if not all(states):
                continue  # a model that never trained: fresh moments
            avg, sq = torch.zeros_like(stack.flat), torch.zeros_like(stack.flat)
            steps = set()
            for s, (mod, st) in enumerate(zip(module, states, strict=True)):
                for _, layer, kind, path, param in stack._pairs(mod):
                    steps.add(float(st[param]["step"]))
                    for dst, key in ((avg, "exp_avg"), (sq, "exp_avg_sq")):
                        stack.put(dst, s, layer, kind, path, st[param][key])
            if len(steps) != 1:
                raise ValueError(f"seed batch: the models have taken different numbers of Adam steps ({sorted(steps)})")
            step = torch.tensor(steps.pop(), device=self.device)
            opt.state[stack.flat] = {"step": step, "exp_avg": avg, "exp_avg_sq": sq}

    # ------------------------------------------------------------------ acting
    def start(self, seeded: bool) -> None:
        """Reset every environment: seeded with the jobs' seeds for a fresh run, from the restored states for a
        resumed one."""
        if self.envs is not None:  # as DummyVecEnv.reset: seeded for a fresh run, the restored generators else
            self.envs.reset([j.seed for j in self.jobs] if seeded else None)
            for v in self.venvs:
                v._reset_seeds()
            self.last_obs = self.envs.obs[:, None, :].astype(np.float32)
            return
        for j, v in zip(self.jobs, self.venvs, strict=True):
            if seeded:
                v.seed(j.seed)
            else:  # building the SB3 model queued the seed for the next reset; a resumed run restored the states
                v._reset_seeds()
        self.last_obs = np.stack([v.reset() for v in self.venvs]).astype(np.float32)

    @torch.no_grad()
    def _actions(self) -> np.ndarray:
        """``(S, n_envs, act)`` scaled actions in [-1, 1]: uniform during the warm-up, then the actor plus noise."""
        shape = (self.n_envs, self.low.shape[0])
        if self.num_timesteps < self.learning_starts:
            return np.stack([r.uniform(-1.0, 1.0, shape) for r in self.rngs]).astype(np.float32)
        a = self.actor
        # each observation repeated to ACT_ROWS rows: every tensor of the pass is then a whole number of vectors
        # long, and no element goes through a kernel's scalar tail (whose tanh differs from the vector one's)
        obs = torch.from_numpy(np.repeat(self.last_obs, ACT_ROWS, axis=1)).to(self.device)
        scaled = a.outputs(forward(a.layers(), a.inputs(obs), a.tanh))[:, ::ACT_ROWS].cpu().numpy()
        noise = np.stack([r.normal(0.0, self.hp.action_noise_std, shape) for r in self.rngs])
        return np.clip(scaled + noise, -1.0, 1.0).astype(np.float32)

    def learn_step(self) -> np.ndarray:
        """One environment step of every seed and, past ``learning_starts``, one update (SB3's ``learn`` with
        ``train_freq = gradient_steps = 1``); returns :meth:`step`'s episode ends."""
        ended = self.step()
        if self.num_timesteps > self.learning_starts:
            self.update()
        return ended

    def step(self) -> np.ndarray:
        """One environment step of every seed; returns which seeds ended an episode on every sub-environment."""
        scaled = self._actions()
        env_act = self.low + np.float32(0.5) * (scaled + np.float32(1.0)) * (self.high - self.low)
        if self.envs is not None:
            return self._record(scaled, *self._step_batched(env_act))
        new_obs, rewards, not_done, ended = [], [], [], []
        for s, v in enumerate(self.venvs):
            obs, rew, dones, infos = v.step(env_act[s])
            nxt = np.array(obs, dtype=np.float32, copy=True)
            timeout = np.zeros(self.n_envs, np.float32)
            for i, d in enumerate(dones):
                if d:
                    nxt[i] = infos[i]["terminal_observation"]
                    timeout[i] = float(infos[i].get("TimeLimit.truncated", False))
            new_obs.append((obs, nxt))
            rewards.append(rew)
            not_done.append(1.0 - dones.astype(np.float32) * (1.0 - timeout))
            ended.append(bool(np.all(dones)))
        obs = np.stack([o for o, _ in new_obs]).astype(np.float32)
        next_obs = np.stack([n for _, n in new_obs])
        return self._record(scaled, obs, next_obs, np.stack(rewards), np.stack(not_done), np.array(ended))

    def _step_batched(self, env_act: np.ndarray) -> tuple:
        """:meth:`step`'s transitions from the seeds' environments stepped as one batch (one sub-environment per
        seed): what each one's ``DummyVecEnv`` gives, a time-out stored as not terminal."""
        obs, rew, ended, final = self.envs.step(env_act[:, 0])
        obs = obs[:, None, :].astype(np.float32)
        nxt = obs.copy() if final is None else final[:, None, :].astype(np.float32)
        rew = rew.astype(np.float32)[:, None]
        return obs, nxt, rew, np.ones((self.S, 1), np.float32), np.full(self.S, ended)

    def _record(self, scaled, obs, next_obs, rewards, not_done, ended) -> np.ndarray:
        """Store one step's transitions, advance the counters and the episode returns; which seeds ended."""
        self.num_timesteps += self.n_envs
        rew = rewards.astype(np.float32)
        self.buf.add(self.last_obs, next_obs, scaled, rew, not_done)
        self.last_obs = obs
        self._returns += rew.sum(axis=1)
        for s in np.flatnonzero(ended):
            self.curves[s].append([int(self.num_timesteps), float(self._returns[s])])
            self._returns[s] = 0.0
        return ended

    # ------------------------------------------------------------------ learning
    @torch.no_grad()
    def update(self) -> None:
        """One TD3 update of every seed (module docstring)."""
        self.n_updates += 1
        B = self.batch_size
        obs, act, next_obs, rew, not_done = (t.to(self.device) for t in self.buf.sample(self.rngs, B))
        at, ct, c = self.actor_t, self.critic_t, self.critic
        next_act = at.outputs(forward(at.layers(), at.inputs(next_obs), at.tanh))
        if self.target_clip > 0:
            shape = (B, act.shape[-1])
            noise = np.stack([r.normal(0.0, self.target_noise, shape) for r in self.rngs]).astype(np.float32)
            next_act = next_act + torch.from_numpy(noise).to(self.device).clamp_(-self.target_clip, self.target_clip)
        next_q = ct.outputs(forward(ct.layers(), ct.inputs(torch.cat([next_obs, next_act.clamp(-1, 1)], 2)), False))
        target = rew + not_done * self.gamma * next_q.amin(1)  # (S, B, 1)
        kept: list = []
        q = forward(c.layers(), c.inputs(torch.cat([obs, act], 2)), False, keep=kept)
        diff = c.outputs(q) - target.unsqueeze(1)
        grads: list = []
        backward(c.layers(), kept, q, c.output_grad(diff.mul_(2.0 / B)), False, grads)
        c.set_grads(grads)
        self.opt_critic.step()
        c.changed()
        if self.n_updates % self.policy_delay == 0:
            a = self.actor
            kept_a: list = []
            y = forward(a.layers(), a.inputs(obs), a.tanh, keep=kept_a)
            first = c.layers(first=True)
            kept_q: list = []
            q1 = forward(first, torch.cat([obs, a.outputs(y)], 2), False, keep=kept_q)
            gx = backward(first, kept_q, q1, torch.full_like(q1, -1.0 / B), False, None, inputs=True)
            grads = []
            backward(a.layers(), kept_a, y, a.output_grad(gx[..., obs.shape[-1] :]), a.tanh, grads)
            a.set_grads(grads)
            self.opt_actor.step()
            a.changed()
            for target, source in ((ct, c), (at, a)):
                target.flat.detach().mul_(1 - self.tau).add_(source.flat.detach(), alpha=self.tau)
                target.changed()

    # ------------------------------------------------------------------ models, checkpoints
    def model(self, s: int, moments: bool = False):
        """Seed ``s``'s SB3 model with the batch's current weights (and with ``moments`` its Adam state)."""
        m = self.models[s]
        p = m.policy
        ma = self.opt_actor.state.get(self.actor.flat) if moments else None
        mc = self.opt_critic.state.get(self.critic.flat) if moments else None
        self.actor.store(s, p.actor.mu, ma, p.actor.optimizer)
        self.critic.store(s, p.critic, mc, p.critic.optimizer)
        self.actor_t.store(s, p.actor_target.mu)
        self.critic_t.store(s, p.critic_target)
        m.num_timesteps = self.num_timesteps
        m._n_updates = self.n_updates
        return m

    def state(self) -> dict:
        stacks = {k: getattr(self, k).flat.detach().cpu().clone() for k in STACKS}
        return {
            "stacks": stacks,
            "opt_actor": self.opt_actor.state_dict(),
            "opt_critic": self.opt_critic.state_dict(),
            "buffer": self.buf.__dict__,
            "rngs": [r.bit_generator.state for r in self.rngs],
            "env_rngs": [_env_rng_states(v) for v in self.venvs],
            "returns": self._returns.copy(),
            "num_timesteps": self.num_timesteps,
            "n_updates": self.n_updates,
            "curves": self.curves,
            "selections": self.selections,
        }

    def restore(self, st: dict) -> None:
        with torch.no_grad():
            for k, flat in st["stacks"].items():
                getattr(self, k).flat.copy_(flat)
                getattr(self, k).changed()
        self.opt_actor.load_state_dict(st["opt_actor"])
        self.opt_critic.load_state_dict(st["opt_critic"])
        self.buf.__dict__.update(st["buffer"])
        for r, s in zip(self.rngs, st["rngs"], strict=True):
            r.bit_generator.state = s
        for v, s in zip(self.venvs, st["env_rngs"], strict=True):
            _set_env_rng_states(v, s)
        self._returns = st["returns"]
        self.num_timesteps, self.n_updates = st["num_timesteps"], st["n_updates"]
        self.curves, self.selections = st["curves"], st["selections"]
