"""Exact posterior (true model mean, no surrogate) of discrepancy2 with the route's
discrepancy term at prior scale eta x |y_j|: coverage per factor, mean width, held-out
coverage, seeds 0-49."""
import sys, json
sys.path.insert(0, "/work/wt27/bench")
import numpy as np
from calibration import heldout
from calibration_functions import PROBLEMS, Instance
from demcal.doe.bayes import MCMCSettings, Observation, Parameter, Space, sample_posterior
p = PROBLEMS["discrepancy2"]
out = {}
for eta in (0.0, 0.02, 0.05):
    cov, w, ho = [], [], []
    for s in range(50):
        inst = Instance(p, s)
        obs = [Observation(f"y{j+1}", float(inst.measured[j]), float(inst.std_error[j]),
                           eta * abs(float(inst.measured[j]))) for j in range(p.r)]
        space = Space([Parameter(f"u{i+1}", 0.0, 1.0) for i in range(p.k)])
        S = sample_posterior(lambda U: (p.simulate(U)[:, :p.r], np.zeros((U.shape[0], p.r))),
                             obs, space, seed=s, settings=MCMCSettings(n_steps=800, burn=300, thin=2)).unit
        lo, hi = np.quantile(S, 0.025, axis=0), np.quantile(S, 0.975, axis=0)
        cov += list((inst.truth >= lo) & (inst.truth <= hi)); w.append(float(np.mean(hi - lo)))
        ho.append(heldout(inst, S))
    out[str(eta)] = {"coverage_per_factor": float(np.mean(cov)), "width_mean": float(np.mean(w)),
                     "heldout_coverage": float(np.mean(ho))}
    print(eta, out[str(eta)], flush=True)
json.dump(out, open("/work/wt27/bench/results/probe/exact_discrepancy2.json", "w"), indent=1)
