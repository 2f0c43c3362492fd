"""smarttaxi.train + pandas + matplotlib: a learning curve with the exact optimum as a line.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/train_pandas_plot.py [--algo dyna-q] [--out curve.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")  # files, no window
import matplotlib.pyplot as plt  # noqa: E402

import smarttaxi  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description="Train with smarttaxi.train and plot the learning curve")
    ap.add_argument("--algo", default="dyna-q")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="learning_curve.png")
    args = ap.parse_args()
    result = smarttaxi.train(args.algo, episodes=args.episodes, seed=args.seed)
    df = result.to_pandas()
    df["mean100"] = df["return"].rolling(100, min_periods=1).mean()
    optimum = smarttaxi.solve()["optimum"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(df["episode"], df["return"], lw=0.5, alpha=0.4, label="return per episode")
    ax.plot(df["episode"], df["mean100"], lw=2, label="mean of the last 100")
    ax.axhline(optimum, color="k", ls="--", lw=1, label=f"exact optimum {optimum:.2f}")
    if result.first_optimal_episode >= 0:
        ax.axvline(result.first_optimal_episode, color="g", lw=1, label=f"greedy policy optimal (episode {result.first_optimal_episode})")
    ax.set_ylim(-220, 20)
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax.set_title(f"{args.algo} on Taxi-v3, seed {args.seed}")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    e = result.evaluation
    print(f"{args.algo}: {len(df)} episodes, exact return {e['exact_return']:.4f} of {e['optimum']:.4f}; wrote {args.out}")


if __name__ == "__main__":
    main()
