"""One peer run: imitation's PreferenceComparisons (or a true-reward reference) on one of pbrl's tasks.

    benchmarks/peers/.venv/bin/python benchmarks/peers/run_peer.py --task copy_memory --seed 0 \\
        --algo ppo --reward preferences --fragment whole --comparisons 7000 --wall-cap 250 --out runs/peers/x

Runs in the peer venv (benchmarks/peers/make_env.py), without pbrl: the tasks are `peer_envs`, the teacher is
`peer_teacher.OracleGatherer` (pbrl's oracle: the higher true return of the fragment wins, ties 0.5).

What is run (imitation 1.0.1's documented Pendulum example, docs/algorithms/preference_comparisons.rst, where
it applies; every value is written to the summary):
- the agent: SB3's PPO("MlpPolicy") or sb3-contrib's RecurrentPPO("MlpLstmPolicy") on
  ``imitation.util.util.make_vec_env(task, n_envs=8)``, with the example's n_steps = 2048 // n_envs,
  clip_range 0.1, ent_coef 0.01, gae_lambda 0.95, n_epochs 10, gamma 0.97, learning_rate 2e-3 (the example's
  FeedForward32Policy is replaced by each library's default MLP policy; ``--rl-kwargs`` overrides any of them);
- --reward preferences: PreferenceComparisons with BasicRewardNet (normalize_input_layer=RunningNorm; inputs
  per --reward-inputs), RandomFragmenter(warning_threshold=0), OracleGatherer, BasicRewardTrainer
  (CrossEntropyRewardLoss, epochs 10), AgentTrainer(exploration_frac 0.05; 0 for RecurrentPPO, whose stateful
  policy imitation's ExplorationWrapper refuses), initial_comparison_frac 0.1,
  initial_epoch_multiplier 4, query_schedule "hyperbolic", --num-iterations (the example's comment: "Set to 60
  for better performance"); PreferenceComparisons.train(total_timesteps, total_comparisons);
- --reward true_reward: the same agent trained on the env's own reward (a reference, no preferences).

The run stops when its schedule is done or when its training wall time reaches --wall-cap (checked at every
vector-env step, every preference batch, every reward-model minibatch and every agent gradient step). The
training clock starts after the setup (venv, agent, reward net: ``setup_s`` in the summary); evaluation time is
not training time: the cap and the points' ``wall_s`` leave it out (``elapsed_s`` has it). The summary also
gives CPU seconds (this process, all threads), which depend less on what else the machine runs.

Evaluation: the policy (deterministic, as SB3's evaluate_policy) plays --eval-episodes fresh episodes, reset
seeds drawn like pbrl's (integers in [0, 2^31) from PCG64 keyed by (seed, "eval_seeds"), as pbrl.rng.stream),
true return = the float32 rewards summed in float64 (pbrl.evolution.rollout.Episodes.returns). A point is
taken at the start, whenever --eval-every-s of training wall time, --eval-every-prefs preferences or
--eval-every-steps env steps have passed since the last point of that kind, and at the end.

Output in --out: points.jsonl (one JSON object per point), summary.json (config, versions, machine, totals),
imitation/ (imitation's CSV log: reward-model loss and accuracy per iteration).
"""

from __future__ import annotations

import os

os.environ.setdefault("TQDM_DISABLE", "1")  # imitation's reward-model progress bars

import argparse
import json
import platform
import sys
import time
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peer_envs  # noqa: E402  (registers the tasks with gymnasium)
import peer_teacher  # noqa: E402

IMITATION_DEFAULT_FRAGMENT = 100  # PreferenceComparisons(fragment_length=100), its default
PBRL_EPISODES = 100_000  # pbrl's budget (conf/train.yaml budget.episodes) for the default --total-timesteps
# imitation 1.0.1 docs, preference comparisons example (Pendulum-v1): the agent's settings besides n_steps
DOC_AGENT_KWARGS = {
    "clip_range": 0.1,
    "ent_coef": 0.01,
    "gae_lambda": 0.95,
    "n_epochs": 10,
    "gamma": 0.97,
    "learning_rate": 2e-3,
}
DOC_ROLLOUT = 2048  # n_steps = 2048 // venv.num_envs
DOC_N_ENVS = 8  # imitation.util.util.make_vec_env's default n_envs
DOC_PC = {  # PreferenceComparisons / AgentTrainer / BasicRewardTrainer settings of the example
    "transition_oversampling": 1,
    "initial_comparison_frac": 0.1,
    "initial_epoch_multiplier": 4,
    "query_schedule": "hyperbolic",
    "exploration_frac": 0.05,
    "fragmenter_warning_threshold": 0,
}


# SB3 needs finite bounds on a Box action space; Copy Memory's is unbounded (pbrl's policies have a linear
# output). The peer runs declare it [0, 1], the range of every reward target: clipping an action into it never
# lowers a reward, so the task's optimum (return 0) and every policy's best response are unchanged. SB3 clips
# its actions to the declared space; `BoundActions` clips too, for anything else that steps the env.
ACTION_BOUNDS = {"copy_memory": (0.0, 1.0), "pendulum_xy": None}


def bound_actions(env, low: float, high: float):
    """env with action space Box(low, high) float32, its actions clipped to it before env.step."""
    import gymnasium
    from gymnasium import spaces

    class BoundActions(gymnasium.ActionWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.action_space = spaces.Box(low, high, env.action_space.shape, np.float32)

        def action(self, action):
            return np.clip(np.asarray(action, dtype=np.float32), low, high)

    return BoundActions(env)


class WallCap(Exception):
    """The run's training wall time reached --wall-cap."""


def stream(seed: int, name: str) -> np.random.Generator:
    """pbrl.rng.stream: a PCG64 generator keyed by (seed, name)."""
    key = zlib.crc32(name.encode())
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key,))))


class Evaluator:
    """The current policy's true return over n fresh episodes, played in lockstep (all episodes of a task
    have the same length), one batched predict per step."""

    def __init__(self, task: str, model, recurrent: bool, n: int, seed: int) -> None:
        cls = {"copy_memory": peer_envs.CopyMemoryEnv, "pendulum_xy": peer_envs.PendulumXYEnv}[task]
        self.envs = [cls() for _ in range(n)]
        self.steps = peer_envs.EPISODE_STEPS[task]
        self.model, self.recurrent, self.n = model, recurrent, n
        self.rng = stream(seed, "eval_seeds")

    def __call__(self) -> np.ndarray:
        seeds = self.rng.integers(0, 2**31, size=self.n, dtype=np.int64)
        obs = np.stack([env.reset(seed=int(s))[0] for env, s in zip(self.envs, seeds)])
        rewards = np.zeros((self.n, self.steps), dtype=np.float32)
        state, starts = None, np.ones(self.n, dtype=bool)
        for t in range(self.steps):
            if self.recurrent:
                actions, state = self.model.predict(obs, state=state, episode_start=starts, deterministic=True)
                starts = np.zeros(self.n, dtype=bool)
            else:
                actions, _ = self.model.predict(obs, deterministic=True)
            for i, env in enumerate(self.envs):
                o, r, term, _, _ = env.step(actions[i])
                obs[i], rewards[i, t] = o, r
                if term and t + 1 < self.steps:
                    raise RuntimeError(f"evaluation episode ended after {t + 1} of {self.steps} steps")
        return rewards.sum(axis=1, dtype=np.float64)


class Progress:
    """Counters (env steps, episodes, preferences), the wall cap, and the evaluation points."""

    def __init__(self, args, out: Path) -> None:
        self.cap = float(args.wall_cap)
        self.every = {"wall": args.eval_every_s, "prefs": args.eval_every_prefs, "steps": args.eval_every_steps}
        self.next = dict(self.every)
        self.env_steps = self.episodes = self.preferences = self.points = 0
        self.iteration = 0
        self.reward_accuracy = self.reward_loss = None
        self.reward_train_s = self.reward_train_cpu_s = 0.0  # in the reward trainer, evaluations left out
        self.reward_minibatches = 0
        self.eval_s = self.eval_cpu_s = 0.0
        self.cpu0 = time.process_time()
        self.evaluator: Evaluator | None = None
        self.agent = None
        self.file = open(out / "points.jsonl", "w")
        self.created = self.t0 = time.perf_counter()
        self.last = None

    def start(self) -> None:
        """Start the training clock (after the setup: venv, agent, reward model) and take the first point."""
        self.t0, self.cpu0 = time.perf_counter(), time.process_time()
        self.eval_s = self.eval_cpu_s = 0.0
        self.evaluate(["start"])

    def train_s(self) -> float:
        return time.perf_counter() - self.t0 - self.eval_s

    def train_cpu_s(self) -> float:
        """This process's CPU time (all its threads) in training: load-independent where wall time is not."""
        return time.process_time() - self.cpu0 - self.eval_cpu_s

    def check_cap(self) -> None:
        if self.train_s() >= self.cap:
            raise WallCap

    def tick(self) -> None:
        """Raise WallCap past the cap; else take a point if one is due."""
        t = self.train_s()
        if t >= self.cap:
            raise WallCap
        now = {"wall": t, "prefs": self.preferences, "steps": self.env_steps}
        due = [k for k, every in self.every.items() if every and now[k] >= self.next[k]]
        for k in due:
            while self.next[k] <= now[k]:
                self.next[k] += self.every[k]
        if due:
            self.evaluate(due)

    def add_steps(self, n_steps: int, n_done: int) -> None:
        self.env_steps += n_steps
        self.episodes += n_done
        self.tick()

    def add_preferences(self, n: int) -> None:
        self.preferences += n
        self.tick()

    def evaluate(self, triggers: list[str]) -> dict:
        wall = self.train_s()
        t, c = time.perf_counter(), time.process_time()
        returns = self.evaluator()
        dt = time.perf_counter() - t
        self.eval_s += dt
        self.eval_cpu_s += time.process_time() - c
        point = {
            "point": self.points,
            "trigger": triggers,
            "wall_s": round(wall, 4),
            "elapsed_s": round(time.perf_counter() - self.t0, 4),
            "cpu_s": round(self.train_cpu_s(), 4),
            "env_steps": self.env_steps,
            "agent_steps": int(self.agent.num_timesteps),
            "episodes": self.episodes,
            "preferences": self.preferences,
            "iteration": self.iteration,
            "reward_accuracy": self.reward_accuracy,
            "eval_episodes": len(returns),
            "eval_return_mean": float(returns.mean()),
            "eval_return_std": float(returns.std()),
            "eval_return_min": float(returns.min()),
            "eval_return_max": float(returns.max()),
            "eval_s": round(dt, 4),
        }
        self.file.write(json.dumps(point) + "\n")
        self.file.flush()
        self.points += 1
        self.last = point
        return point


def counting_venv(venv, progress: Progress):
    """A VecEnvWrapper under everything the agent and imitation add: counts env steps and finished episodes,
    and calls progress.tick() after each vector step."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class Counting(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rews, dones, infos = self.venv.step_wait()
            progress.add_steps(self.num_envs, int(np.count_nonzero(dones)))
            return obs, rews, dones, infos

    return Counting(venv)


def fragment_length(arg: str, task: str) -> int:
    steps = peer_envs.EPISODE_STEPS[task]
    n = {"whole": steps, "default": IMITATION_DEFAULT_FRAGMENT}.get(arg)
    n = int(arg) if n is None else n
    if not 1 <= n <= steps:
        raise SystemExit(
            f"--fragment {arg} = {n} steps, but {task}'s episodes have {steps}: imitation's RandomFragmenter "
            f"drops every trajectory shorter than the fragment (and then has none). On {task} use 1..{steps} "
            f"('whole' = {steps})."
        )
    return n


def planned_schedule(total: int, num_iterations: int, frac: float, name: str) -> list[int]:
    """The comparisons per round that PreferenceComparisons.train computes (and prints) for these settings."""
    from imitation.algorithms.preference_comparisons import QUERY_SCHEDULES
    from imitation.util import util

    initial = int(total * frac)
    probs = np.vectorize(QUERY_SCHEDULES[name])(np.linspace(0, 1, num_iterations))
    probs = probs / np.sum(probs)
    return [initial] + util.oric(probs * (total - initial)).tolist()


def versions() -> dict:
    import gymnasium
    import imitation
    import sb3_contrib
    import stable_baselines3
    import torch

    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "imitation": imitation.__version__,
    }


def machine() -> dict:
    import torch

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count()
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": usable,
        "torch_threads": torch.get_num_threads(),
        "loadavg_start": list(os.getloadavg()),
    }


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=tuple(peer_envs.ENV_IDS), required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--algo", choices=("ppo", "recurrent_ppo"), required=True)
    p.add_argument("--reward", choices=("preferences", "true_reward"), required=True)
    p.add_argument(
        "--fragment",
        default="whole",
        help="fragment length: 'whole' (the episode), 'default' (imitation's 100) or a number of steps",
    )
    p.add_argument("--comparisons", type=int, default=0, help="the preference budget (total_comparisons)")
    p.add_argument("--wall-cap", type=float, required=True, help="seconds of training wall time")
    p.add_argument(
        "--total-timesteps",
        type=int,
        default=None,
        help=f"env steps PreferenceComparisons.train (or learn) plans for; default pbrl's {PBRL_EPISODES} episodes",
    )
    p.add_argument("--num-iterations", type=int, default=60)
    p.add_argument("--n-envs", type=int, default=DOC_N_ENVS)
    p.add_argument("--rl-kwargs", default="{}", help="JSON: agent settings over the documented ones")
    p.add_argument("--reward-epochs", type=int, default=10)
    p.add_argument(
        "--reward-inputs",
        choices=("paper", "obs_act"),
        default="paper",
        help="BasicRewardNet inputs: paper = (obs, act, next obs) (use_next_state=True: the observation each "
        "action led to, as pbrl's model.input=paper); obs_act = imitation's default (obs, act)",
    )
    p.add_argument("--eval-episodes", type=int, default=32)
    p.add_argument("--eval-every-s", type=float, default=None, help="default: wall cap / 20")
    p.add_argument("--eval-every-prefs", type=int, default=None, help="default: comparisons / 20")
    p.add_argument("--eval-every-steps", type=int, default=None, help="default: total timesteps / 20")
    p.add_argument("--torch-threads", type=int, default=1, help="1: one run per core")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    steps = peer_envs.EPISODE_STEPS[args.task]
    args.fragment_steps = fragment_length(args.fragment, args.task) if args.reward == "preferences" else None
    if args.reward == "preferences" and args.comparisons < 1:
        p.error("--reward preferences needs --comparisons >= 1")
    if args.reward == "true_reward":
        args.comparisons = 0
        args.schedule = None
    else:
        args.schedule = planned_schedule(
            args.comparisons, args.num_iterations, DOC_PC["initial_comparison_frac"], DOC_PC["query_schedule"]
        )
        if min(args.schedule) < 1:  # sample(0) gives no trajectories and RandomFragmenter raises
            p.error(
                f"--comparisons {args.comparisons} over {args.num_iterations} iterations plans a round without "
                f"comparisons ({args.schedule}), where imitation's RandomFragmenter fails: raise --comparisons "
                "or lower --num-iterations"
            )
    if args.total_timesteps is None:
        args.total_timesteps = PBRL_EPISODES * steps
    if args.eval_every_s is None:
        args.eval_every_s = args.wall_cap / 20
    if args.eval_every_prefs is None:
        args.eval_every_prefs = max(1, args.comparisons // 20) if args.comparisons else 0
    if args.eval_every_steps is None:
        args.eval_every_steps = max(1, args.total_timesteps // 20)
    return args


def run(args: argparse.Namespace) -> dict:
    import torch

    torch.set_num_threads(args.torch_threads)
    from imitation.algorithms import preference_comparisons as pc
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util import logger as imit_logger
    from imitation.util.networks import RunningNorm
    from imitation.util.util import make_vec_env
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    machine_info = machine()
    progress = Progress(args, out)
    rng = np.random.default_rng(args.seed)
    bounds = ACTION_BOUNDS[args.task]
    wrappers = None if bounds is None else [lambda e, i: bound_actions(e, *bounds)]
    venv = make_vec_env(peer_envs.ENV_IDS[args.task], rng=rng, n_envs=args.n_envs, post_wrappers=wrappers)
    env = counting_venv(venv, progress)
    recurrent = args.algo == "recurrent_ppo"
    agent_kwargs = {**DOC_AGENT_KWARGS, "n_steps": DOC_ROLLOUT // args.n_envs, **json.loads(args.rl_kwargs)}
    cls, policy = (RecurrentPPO, "MlpLstmPolicy") if recurrent else (PPO, "MlpPolicy")
    agent = cls(policy, env, seed=args.seed, verbose=0, device="cpu", **agent_kwargs)
    progress.agent = agent
    # The cap is also checked before each of the agent's gradient steps (RecurrentPPO's update of one rollout
    # takes seconds); only checked there: a point taken mid-update would see a half-updated policy.
    optimizer_step = agent.policy.optimizer.step

    def capped_step(*a, **k):
        progress.check_cap()
        return optimizer_step(*a, **k)

    agent.policy.optimizer.step = capped_step
    progress.evaluator = Evaluator(args.task, agent, recurrent, args.eval_episodes, args.seed)

    config = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
    config["agent"] = {"class": cls.__name__, "policy": policy, **agent_kwargs}
    config["action_bounds"] = bounds  # the action space the agent sees (None: the task's own)
    gatherer = None
    if args.reward == "preferences":
        use_next = args.reward_inputs == "paper"
        reward_net = BasicRewardNet(
            env.observation_space,
            env.action_space,
            normalize_input_layer=RunningNorm,
            use_state=True,
            use_action=True,
            use_next_state=use_next,
            use_done=False,
        )

        class CappedRewardTrainer(pc.BasicRewardTrainer):
            """BasicRewardTrainer that checks the wall cap (and takes due points) before each minibatch and
            keeps the last training loss and accuracy."""

            def _training_inner_loop(self, fragment_pairs, preferences):
                progress.tick()
                progress.reward_minibatches += 1
                return super()._training_inner_loop(fragment_pairs, preferences)

            def train(self, dataset, epoch_multiplier: float = 1.0) -> None:
                t, c, e, ec = time.perf_counter(), time.process_time(), progress.eval_s, progress.eval_cpu_s
                try:
                    super().train(dataset, epoch_multiplier)
                finally:
                    progress.reward_train_s += time.perf_counter() - t - (progress.eval_s - e)
                    progress.reward_train_cpu_s += time.process_time() - c - (progress.eval_cpu_s - ec)
                for key, value in self.logger.name_to_value.items():
                    if key.endswith("reward/final/train/accuracy"):
                        progress.reward_accuracy = float(value)
                    elif key.endswith("reward/final/train/loss"):
                        progress.reward_loss = float(value)

        reward_trainer = CappedRewardTrainer(
            preference_model=pc.PreferenceModel(reward_net),
            loss=pc.CrossEntropyRewardLoss(),
            epochs=args.reward_epochs,
            rng=rng,
        )
        gatherer = peer_teacher.OracleGatherer(
            return_scale=peer_teacher.RETURN_SCALE[args.task], rng=rng, on_answers=progress.add_preferences
        )
        # imitation's ExplorationWrapper refuses stateful policies ("does not support stateful policies"):
        # RecurrentPPO's trajectories come from the agent alone (AgentTrainer's default exploration_frac 0)
        exploration = 0.0 if recurrent else DOC_PC["exploration_frac"]
        logger = imit_logger.configure(folder=str(out / "imitation"), format_strs=["csv"])
        trainer = pc.AgentTrainer(
            algorithm=agent,
            reward_fn=reward_net,
            venv=env,
            exploration_frac=exploration,
            rng=rng,
        )
        algo = pc.PreferenceComparisons(
            trainer,
            reward_net,
            num_iterations=args.num_iterations,
            fragmenter=pc.RandomFragmenter(warning_threshold=DOC_PC["fragmenter_warning_threshold"], rng=rng),
            preference_gatherer=gatherer,
            reward_trainer=reward_trainer,
            fragment_length=args.fragment_steps,
            transition_oversampling=DOC_PC["transition_oversampling"],
            initial_comparison_frac=DOC_PC["initial_comparison_frac"],
            initial_epoch_multiplier=DOC_PC["initial_epoch_multiplier"],
            query_schedule=DOC_PC["query_schedule"],
            custom_logger=logger,
        )
        config["preference_comparisons"] = {
            **DOC_PC,
            "exploration_frac": exploration,
            "reward_epochs": args.reward_epochs,
        }
        config["reward_net"] = {
            "class": "BasicRewardNet",
            "normalize_input_layer": "RunningNorm",
            "inputs": ["obs", "act", "next_obs"] if use_next else ["obs", "act"],
        }
        config["teacher"] = {
            "class": "OracleGatherer",
            "beta": "inf",
            "ties": 0.5,
            "return_scale": peer_teacher.RETURN_SCALE[args.task],
            "returns": "fragment's float32 rewards summed in float64",
        }

        def iteration_done(i: int) -> None:
            progress.iteration = i + 1

        def train() -> None:
            algo.train(args.total_timesteps, args.comparisons, callback=iteration_done)

    else:

        def train() -> None:
            agent.learn(total_timesteps=args.total_timesteps)

    setup_s = time.perf_counter() - progress.created
    progress.start()
    cap_reached = False
    try:
        train()
    except WallCap:
        cap_reached = True
    train_s, train_cpu_s = progress.train_s(), progress.train_cpu_s()
    final = progress.evaluate(["final"])
    progress.file.close()
    machine_info["loadavg_end"] = list(os.getloadavg())
    summary = {
        "config": config,
        "versions": versions(),
        "machine": machine_info,
        "cap_reached": cap_reached,
        "finished": not cap_reached,
        "train_wall_s": round(train_s, 4),
        "train_cpu_s": round(train_cpu_s, 4),
        "eval_wall_s": round(progress.eval_s, 4),
        "wall_s": round(time.perf_counter() - progress.t0, 4),
        "setup_s": round(setup_s, 4),
        "env_steps": progress.env_steps,
        "agent_steps": int(agent.num_timesteps),
        "episodes": progress.episodes,
        "env_steps_per_s": round(progress.env_steps / train_s, 2) if train_s > 0 else None,
        "env_steps_per_cpu_s": round(progress.env_steps / train_cpu_s, 2) if train_cpu_s > 0 else None,
        "preferences": progress.preferences,
        "ties": gatherer.ties if gatherer is not None else 0,
        "query_schedule": args.schedule,
        "iterations_done": progress.iteration,
        "reward_train_s": round(progress.reward_train_s, 4),
        "reward_train_cpu_s": round(progress.reward_train_cpu_s, 4),
        "reward_minibatches": progress.reward_minibatches,
        "reward_accuracy": progress.reward_accuracy,
        "reward_loss": progress.reward_loss,
        "points": progress.points,
        "final_eval_return_mean": final["eval_return_mean"],
        "final_eval_return_std": final["eval_return_std"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> None:
    summary = run(parse(argv))
    s = summary
    print(
        f"{s['config']['task']} {s['config']['algo']} {s['config']['reward']}: {s['env_steps']} env steps, "
        f"{s['preferences']} preferences in {s['train_wall_s']:.1f} s "
        f"({'cap reached' if s['cap_reached'] else 'finished'}), final true return "
        f"{s['final_eval_return_mean']:.4g}"
    )


if __name__ == "__main__":
    main()
