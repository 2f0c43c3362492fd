"""A batch learner on smarttaxi.VectorTaxiEnv: one NumPy Q-table updated from N envs at once.

Each step takes N transitions (one per sub-env) and applies N Q-learning updates in one vectorized
NumPy expression; with autoreset_mode="same_step" a finished sub-env is reset within the step, so
its transition ends at `final_obs` (terminal: no bootstrap; cut by the time limit: bootstrap from
it) and the next observation is already the new episode's. The greedy policy is then judged
exactly from all 300 starts, as in q_learning_numpy.py.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/vector_batch_learner.py [--envs N] [--steps K]
"""

import argparse

import numpy as np

import smarttaxi
from q_learning_numpy import greedy_return, optimal_values


def main():
    ap = argparse.ArgumentParser(description="Batch Q-learning over smarttaxi.VectorTaxiEnv")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=3000, help="vector steps (each is --envs env steps)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    n = args.envs
    vec = smarttaxi.VectorTaxiEnv(n, autoreset_mode="same_step")
    single = smarttaxi.TaxiEnv()
    masks = np.array([single.action_mask(s) for s in range(500)], dtype=bool)
    q = np.where(masks, 20.0, -np.inf)  # optimistic, as q_learning_numpy.py
    rng = np.random.default_rng(args.seed)
    obs, info = vec.reset(seed=args.seed)
    alpha, epsilon = 1.0, 0.1
    idx = np.arange(n)
    for _ in range(args.steps):
        greedy = np.argmax(q[obs], axis=1)
        # a uniform action among each sub-env's allowed ones (info["action_mask"])
        allowed = info["action_mask"].astype(bool)
        pick = np.array([rng.choice(np.flatnonzero(m)) for m in allowed]) if epsilon > 0 else greedy
        actions = np.where(rng.random(n) < epsilon, pick, greedy)
        obs2, rew, term, trunc, info = vec.step(actions)
        nxt = obs2.copy()
        if "final_obs" in info:  # same_step: the transition ended at final_obs, obs2 is the new start
            ended = info["_final_obs"]
            nxt[ended] = np.array(info["final_obs"][ended], dtype=np.int64)
        target = rew + np.where(term, 0.0, np.max(q[nxt], axis=1))
        for i in idx:  # sub-envs may share (s, a): apply their updates one after another
            q[obs[i], actions[i]] += alpha * (target[i] - q[obs[i], actions[i]])
        obs = obs2
    P = single.P
    v_star = optimal_values(P)
    starts = np.flatnonzero(single.initial_state_distrib)
    policy = np.argmax(q, axis=1)
    got = np.array([greedy_return(P, policy, s) for s in starts])
    n_opt = int(np.sum(got == v_star[starts]))
    print(f"{n} envs x {args.steps} steps = {n * args.steps} env steps: exact mean return {got.mean():.4f} "
          f"(optimum {v_star[starts].mean():.4f}), optimal from {n_opt} of {len(starts)} starts")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
