"""The authors' PPO code (Spinning Up, their environment) at fixed update work.

Their per-epoch time depends on where the KL check stops the policy steps,
which depends on the run. To compare with our implementation at equal work,
this times their epochs with the work pinned at both ends:

  all   target_kl = 1e30: every one of the 80 policy and 80 value steps runs
  none  target_kl = -1:   the check stops the policy steps before the first
        (one policy forward pass, as in theirs), then 80 value steps

Our side is `cargo bench -p ppo` (rows "all 80+80 steps" and "0+80 steps").
Run the two back to back, nothing else running:

    cargo bench -p ppo --bench ppo && $VENV/bin/python bench/authors_equal_work.py $SRC 4

$VENV and $SRC as in ../shared/bench/README.md (the authors' repository,
jparras/robust_drl_navigation). MPI, gym 0.25 and plotting are stubbed as in
../shared/bench/time_authors.py; one torch thread.
"""
import os
import sys
import tempfile
import time
import types

import numpy as np

repo, epochs = sys.argv[1], int(sys.argv[2])


def stub_modules():
    """One process, no MPI; gym 0.25 -> gymnasium's spaces; no plotting."""
    import gymnasium
    gym = types.ModuleType("gym")
    gym.Env = gymnasium.Env
    gym.spaces = gymnasium.spaces
    sys.modules["gym"] = gym
    sys.modules["gym.spaces"] = gymnasium.spaces
    mt = types.ModuleType("mpi_tools")
    mt.mpi_fork = lambda *a, **k: None
    mt.proc_id = lambda: 0
    mt.num_procs = lambda: 1
    mt.mpi_avg = lambda x: x
    mt.mpi_sum = lambda x: x
    mt.broadcast = lambda x, root=0: x

    def stats(x, with_min_and_max=False):
        x = np.asarray(x, dtype=np.float32)
        m, s = x.mean(), x.std()
        return (m, s, x.min(), x.max()) if with_min_and_max else (m, s)

    mt.mpi_statistics_scalar = stats
    sys.modules["mpi_tools"] = mt
    mp = types.ModuleType("mpi_pytorch")
    mp.setup_pytorch_for_mpi = lambda: None
    mp.sync_params = lambda m: None
    mp.mpi_avg_grads = lambda m: None
    sys.modules["mpi_pytorch"] = mp
    for name in ["tikzplotlib", "matplotlib", "matplotlib.pyplot", "scipy.ndimage.filters"]:
        sys.modules[name] = types.ModuleType(name)
    sys.modules["tikzplotlib"].save = lambda *a, **k: None
    sys.modules["scipy.ndimage.filters"].uniform_filter1d = lambda x, *a, **k: x
    import scipy.ndimage
    scipy.ndimage.filters = sys.modules["scipy.ndimage.filters"]


stub_modules()
sys.path.insert(0, repo)
import torch  # noqa: E402

torch.set_num_threads(1)
import coreppo  # noqa: E402
import ppo as authors_ppo  # noqa: E402
from adv_envs import UuvPertSingle  # noqa: E402

_store = authors_ppo.PPOBuffer.store


def _store_np2(self, obs, act, rew, val, logp):
    # numpy 2 refuses a 1-element array where a scalar goes (numpy 1.21 took it)
    sc = lambda x: np.asarray(x).reshape(-1)[0] if np.size(x) == 1 else x  # noqa: E731
    return _store(self, obs, act, sc(rew), sc(val), sc(logp))


authors_ppo.PPOBuffer.store = _store_np2


def seconds_per_epoch(target_kl):
    kwargs = dict(actor_critic=coreppo.MLPActorCritic, ac_kwargs=dict(hidden_sizes=[64] * 2), seed=0,
                  gamma=0.9999, clip_ratio=0.2, pi_lr=3e-4, vf_lr=1e-3, train_pi_iters=80, train_v_iters=80,
                  lam=0.97, target_kl=target_kl)
    alg = authors_ppo.PPO(UuvPertSingle, **kwargs)
    d = tempfile.mkdtemp()
    t0 = time.time()
    alg.train(steps_per_epoch=10000, epochs=epochs, data_vals=os.path.join(d, "v.pickle"),
              nn_file=os.path.join(d, "nn"))
    return (time.time() - t0) / epochs


all_steps = seconds_per_epoch(1e30)
no_policy_steps = seconds_per_epoch(-1.0)
print(f"AUTHORS seconds per epoch over {epochs} epochs (torch threads 1): "
      f"all 80+80 steps {all_steps:.3f}, 0+80 steps {no_policy_steps:.3f}")
