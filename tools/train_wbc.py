"""Train the learned whole-body controller (recurrent PPO, Eq. 15-16) on the kinematic model.

    nice -n 10 .venv/bin/python tools/train_wbc.py --run-dir runs/wbc_rho0.3 --rho 0.3 --iterations 300
    ... --resume            continue from runs/.../train_state.pt
    ... --ship              copy the final policy to namo_bt/control/checkpoints/wbc_gru.pt

Writes train_state.pt (resumable), policy.pt (deployable), learning_curve.csv and learning_curve.png.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import torch
from namo_bt.sim.training_env import WBCTrainingEnv

from namo_bt.control.policy import DEFAULT_CHECKPOINT
from namo_bt.control.ppo import PPOConfig, PPOTrainer, plot_curves, read_curve


def main(argv: list[str] | None = None) -> int:
    cfg = PPOConfig()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run-dir", type=Path, default=Path("runs/wbc"))
    ap.add_argument("--iterations", type=int, default=cfg.iterations)
    ap.add_argument("--n-envs", type=int, default=cfg.n_envs)
    ap.add_argument("--rollout", type=int, default=cfg.rollout)
    ap.add_argument("--hidden", type=int, default=cfg.hidden)
    ap.add_argument("--rho", type=float, default=cfg.rho)
    ap.add_argument("--lr", type=float, default=cfg.lr)
    ap.add_argument("--seed", type=int, default=cfg.seed)
    ap.add_argument("--checkpoint-every", type=int, default=cfg.checkpoint_every)
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1: the machine is shared)")
    ap.add_argument("--resume", action="store_true", help="continue from RUN_DIR/train_state.pt")
    ap.add_argument("--ship", action="store_true", help=f"copy the final policy to {DEFAULT_CHECKPOINT}")
    ap.add_argument("--max-minutes", type=float, default=None,
                    help="stop (and checkpoint) after this much wall time; --resume continues later")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--plot-runs", nargs="+", metavar="LABEL=RUN_DIR",
                    help="only plot the learning curves of finished runs into --plot-out, then exit")
    ap.add_argument("--plot-out", type=Path, default=Path("runs/learning_curves.png"))
    args = ap.parse_args(argv)
    if args.plot_runs:
        curves = {}
        for spec in args.plot_runs:
            label, sep, run = spec.rpartition("=")
            csv_path = Path(run) / "learning_curve.csv"
            if not sep or not csv_path.is_file():
                print(f"error: --plot-runs {spec!r}: expected LABEL=RUN_DIR with RUN_DIR/learning_curve.csv",
                      file=sys.stderr)
                return 2
            curves[label] = read_curve(csv_path)
        plot_curves(curves, args.plot_out)
        print(f"wrote {args.plot_out}")
        return 0
    if args.iterations < 1 or args.n_envs < 1 or args.rollout < 1:
        print("error: --iterations, --n-envs and --rollout must be positive", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    config = PPOConfig(iterations=args.iterations, n_envs=args.n_envs, rollout=args.rollout, hidden=args.hidden,
                       rho=args.rho, lr=args.lr, seed=args.seed, checkpoint_every=args.checkpoint_every)
    env = WBCTrainingEnv(config.n_envs, seed=config.seed)
    trainer = PPOTrainer(env, config, args.run_dir)
    if args.resume:
        try:
            resumed = trainer.resume()
        except ValueError as exc:
            print(f"error: --resume: {exc}", file=sys.stderr)
            return 2
        if resumed:
            print(f"resumed {args.run_dir} at iteration {trainer.iteration}")
        else:
            print(f"no checkpoint in {args.run_dir}: starting fresh")
    max_seconds = None if args.max_minutes is None else 60.0 * args.max_minutes
    curve = trainer.train(progress=not args.no_progress, max_seconds=max_seconds)
    trainer.save()
    plot_curves({f"rho={config.rho:g}": curve}, args.run_dir / "learning_curve.png")
    last = curve[-1] if curve else {}
    print(f"done: {trainer.iteration} iterations, {trainer.env_steps} env steps, {trainer.wall_s:.0f} s; "
          f"last mean TCP error {last.get('tcp_err_mean', float('nan')):.4f} m -> {args.run_dir}")
    if args.ship:
        DEFAULT_CHECKPOINT.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.run_dir / "policy.pt", DEFAULT_CHECKPOINT)
        print(f"shipped {DEFAULT_CHECKPOINT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
