"""Tabular Q-learning in NumPy on smarttaxi.TaxiEnv: Gymnasium's Taxi tutorial, judged exactly.

The agent is the tutorial's (epsilon-greedy, a NumPy Q-table, one update per step) with two
changes that make it reach the exact optimum in about 1,000-1,300 episodes (seeds 0-5) instead of
never within 3,000: optimistic initial values (Q = 20, above every return, so untried actions
get tried: S&B section 2.6) and alpha = 1 (the table is deterministic). The judgement
is not a noisy 100-episode mean but exact: value iteration on env.P gives the optimal return of
every one of the 300 start states (their mean is 7.93), and the greedy policy is followed from
each start on the deterministic table. The greedy choice ranges over Gymnasium's action mask
(info["action_mask"]), as the agent's targets do: masked actions never change the state.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/q_learning_numpy.py [--episodes N] [--seed S]
"""

import argparse

import numpy as np

import smarttaxi


def optimal_values(P, n_states=500, n_actions=6):
    """Undiscounted value iteration on Gymnasium's P to its exact fixed point."""
    v = np.zeros(n_states)
    while True:
        q = np.array([[sum(p * (r + (0.0 if t else v[s2])) for p, s2, r, t in P[s][a]) for a in range(n_actions)]
                      for s in range(n_states)])
        v2 = q.max(axis=1)
        if np.array_equal(v2, v):
            return v
        v = v2


def greedy_return(P, policy, start, limit=200):
    """The return of following `policy` from `start` on a deterministic table (TimeLimit 200)."""
    s, ret = start, 0
    for _ in range(limit):
        (_, s2, r, t), = P[s][int(policy[s])]
        ret += r
        if t:
            break
        s = s2
    return ret


def train(episodes, seed, alpha=1.0, gamma=1.0, epsilon=0.1, q0=20.0):
    env = smarttaxi.make("Taxi-v3")
    masks = np.array([env.unwrapped.action_mask(s) for s in range(500)], dtype=bool)
    # Masked actions are -inf: never greedy, and np.argmax of a row is the greedy action.
    q = np.where(masks, q0, -np.inf)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    for _ in range(episodes):
        done = False
        while not done:
            allowed = np.flatnonzero(info["action_mask"])
            a = int(rng.choice(allowed)) if rng.random() < epsilon else int(np.argmax(q[obs]))
            obs2, r, terminated, truncated, info = env.step(a)
            target = r if terminated else r + gamma * np.max(q[obs2])
            q[obs, a] += alpha * (target - q[obs, a])
            obs, done = obs2, terminated or truncated
        obs, info = env.reset()
    return env.unwrapped, q


def main():
    ap = argparse.ArgumentParser(description="Tabular Q-learning in NumPy on smarttaxi.TaxiEnv, evaluated exactly")
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env, q = train(args.episodes, args.seed)
    P = env.P
    v_star = optimal_values(P)
    starts = np.flatnonzero(env.initial_state_distrib)
    policy = np.argmax(q, axis=1)
    got = np.array([greedy_return(P, policy, s) for s in starts])
    best = v_star[starts]
    n_opt = int(np.sum(got == best))
    print(f"greedy policy after {args.episodes} episodes: exact mean return {got.mean():.4f} "
          f"(optimum {best.mean():.4f}), optimal from {n_opt} of {len(starts)} starts")
    return 0 if n_opt == len(starts) else 1


if __name__ == "__main__":
    raise SystemExit(main())
