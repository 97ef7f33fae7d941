"""SAC updates/s: our TorchRL update against a plain hand-written torch SAC update, same
networks, same batch, side by side in one process (issue G's "training speed" ratio).

    .venv/bin/python experiments/benchmark_sac_update.py [--batch 256] [--rounds 5]

Both updates do the same work on the same pre-sampled batch: the target from the delayed
critics and the entropy term, the two critics' TD loss, the actor loss through the
reparametrised tanh-Gaussian, the temperature loss, three Adam steps and the Polyak
update; the plain one in CleanRL's order (critic step, then actor and temperature). Ours
is ``SacAlgorithm.update_step`` (TorchRL ``SACLoss`` + ``SoftUpdate``), the very step
``rlctl train`` runs, eager and with ``algo.compile=true``. The rounds take turns
(plain, ours, ...), so a slow spell of the shared machine hits them all alike; the median
round is reported. Writes ``experiments/results/benchmark_sac_update.md``.
"""

from __future__ import annotations

import argparse
import copy
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))
from benchmark_train import train_config  # noqa: E402 - a sibling script

from rlctl.policies.networks import make_actor  # noqa: E402
from rlctl.train.algorithm import make_algorithm  # noqa: E402
from rlctl.train.builders import make_train_env  # noqa: E402

RESULTS = ROOT / "experiments" / "results" / "benchmark_sac_update.md"


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


class PlainSac:
    """CleanRL-style SAC: two critics and their delayed copies, a tanh-Gaussian actor."""

    def __init__(self, obs: int, act: int, hidden: list[int], gamma: float, tau: float, lr: float):
        self.actor = mlp([obs, *hidden, 2 * act])
        self.critics = [mlp([obs + act, *hidden, 1]) for _ in range(2)]
        self.targets = [copy.deepcopy(c).requires_grad_(False) for c in self.critics]
        self.log_alpha = torch.zeros((), requires_grad=True)
        self.gamma, self.tau, self.target_entropy = gamma, tau, -float(act)
        critic_params = [p for c in self.critics for p in c.parameters()]
        self.opts = [
            torch.optim.Adam(self.actor.parameters(), lr=lr),
            torch.optim.Adam(critic_params, lr=lr),
            torch.optim.Adam([self.log_alpha], lr=lr),
        ]

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc, pre_scale = self.actor(obs).chunk(2, -1)
        scale = nn.functional.softplus(pre_scale + math.log(math.e - 1)) + 1e-4
        u = loc + scale * torch.randn_like(loc)
        a = torch.tanh(u)
        log_p = torch.distributions.Normal(loc, scale).log_prob(u)
        log_p = (log_p - torch.log1p(-a.pow(2) + 1e-6)).sum(-1, keepdim=True)
        return a, log_p

    def update(self, obs, act, rew, next_obs, terminated) -> None:
        """CleanRL's order: the critics' step, then the actor's and the temperature's (the
        actor loss reaches the critics' weights too; their gradients are zeroed next time)."""
        actor_opt, critic_opt, alpha_opt = self.opts
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_a, next_logp = self.sample(next_obs)
            x = torch.cat((next_obs, next_a), -1)
            next_q = torch.min(self.targets[0](x), self.targets[1](x)) - alpha * next_logp
            target = rew + self.gamma * (~terminated) * next_q
        x = torch.cat((obs, act), -1)
        q_loss = sum(0.5 * (c(x) - target).pow(2).mean() for c in self.critics)
        critic_opt.zero_grad()
        q_loss.backward()
        critic_opt.step()
        a, logp = self.sample(obs)
        x = torch.cat((obs, a), -1)
        q_pi = torch.min(self.critics[0](x), self.critics[1](x))
        actor_loss = (alpha * logp - q_pi).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            for c, t in zip(self.critics, self.targets, strict=True):
                for p, tp in zip(c.parameters(), t.parameters(), strict=True):
                    tp.lerp_(p, self.tau)


def rate(fn, seconds: float) -> float:
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        calls += 1
    return calls / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=2.0, help="per round and update")
    args = parser.parse_args()
    torch.manual_seed(0)
    cfg = train_config(f"algo.batch_size={args.batch}", "collector.num_envs=256")
    env = make_train_env(cfg)
    actor = make_actor(cfg)
    with torch.no_grad():
        actor(env.reset())
    ours = make_algorithm(cfg, env, actor)
    ours.store(env.rollout(64, break_when_any_done=False))
    batch = ours.buffer.sample()
    obs, act = batch["observation"], batch["action"]
    nxt = batch["next"]
    plain = PlainSac(
        obs.shape[-1],
        act.shape[-1],
        list(cfg.model.hidden),
        cfg.algo.gamma,
        cfg.algo.tau,
        cfg.optim.lr,
    )
    plain_args = (obs, act, nxt["reward"], nxt["observation"], nxt["terminated"])
    start = time.perf_counter()
    compiled = torch.compile(ours.update_step)
    for _ in range(3):
        compiled(batch)
    compile_s = time.perf_counter() - start
    steps = {
        "plain torch SAC (eager)": lambda: plain.update(*plain_args),
        "rlctl SacAlgorithm.update_step (eager)": lambda: ours.update_step(batch),
        "rlctl, algo.compile=true (torch.compile)": lambda: compiled(batch),
    }
    for step in steps.values():  # warm-up: allocator, Adam state
        for _ in range(5):
            step()
    rounds: dict[str, list[float]] = {name: [] for name in steps}
    for _ in range(args.rounds):
        for name, step in steps.items():
            rounds[name].append(rate(step, args.seconds))
    report(args, rounds, compile_s)


def report(args, rounds: dict[str, list[float]], compile_s: float) -> None:
    plain = statistics.median(next(iter(rounds.values())))
    lines = [
        "# SAC update: rlctl (TorchRL) vs a plain torch update, side by side",
        "",
        "```bash",
        f"python experiments/benchmark_sac_update.py --batch {args.batch} --rounds {args.rounds}",
        "```",
        "",
        f"{platform.machine()}, {torch.get_num_threads()} torch threads, torch "
        f"{torch.__version__}; batch {args.batch}, networks [128, 128] (heading-only actor, "
        f"two critics), {args.rounds} interleaved rounds of {args.seconds:g} s each.",
        "",
        "| update | updates/s (median) | min - max | vs plain |",
        "|---|---|---|---|",
    ]
    for name, runs in rounds.items():
        mid = statistics.median(runs)
        lines.append(
            f"| {name} | {mid:.0f} | {min(runs):.0f} - {max(runs):.0f} | {mid / plain:.2f} |"
        )
    lines += ["", f"Compiling the update took {compile_s:.0f} s (once per run)."]
    RESULTS.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
