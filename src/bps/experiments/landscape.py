"""Fig. 1: the acquisition landscape of ABS on Pendulum with a 2-parameter policy.

A short ABS run stops in the middle of an iteration; on its GP we draw the posterior mean of
the return over the policy plane around the center, the critics' gradient ∇m_θ(θ) (the
deterministic policy gradient), the posterior gradient μ′(θ), the window's data and the
query that MPD's acquisition chooses next.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np

import bps.envs.pendulum2d as pendulum2d
from bps.acquisition import MPDAcquisition, maximize_in_box
from bps.configure import make_config
from bps.methods.abs import ABS
from bps.report.curves import save_figure
from bps.run.runner import Runner

LANDSCAPE_FILE = "landscape.png"
"""Its name in a report folder (`bps report --landscape`)."""


def plot_landscape(out: Path, seed: int = 0) -> Path:
    """Run the short ABS (about a minute) and draw Fig. 1 to the PNG `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = make_config("abs", pendulum2d.ENV_ID)
    # never gated, so that the critics' gradient is what is drawn
    config = config.replace(abs=dataclasses.replace(config.abs, weight_gate="off"))
    bo = dataclasses.replace(config.bo, sigma=0.2, queries=4, window=15, center_rollouts=3,
                             lengthscale_bounds=(0.05, 0.5), acquisition_box=0.5)
    env = dataclasses.replace(config.env, reward_scale=1000.0, normalize_observations=False)
    budget = bo.center_rollouts + bo.window - 1 + bo.center_rollouts + 2  # stop mid-iteration 1
    with tempfile.TemporaryDirectory() as tmp:
        config = config.replace(bo=bo, env=env, run=dataclasses.replace(
            config.run, seed=seed, episodes=budget, out=Path(tmp) / "run", workers=1,
            eval_episodes=1))
        method = Runner(config).run().method
    assert isinstance(method, ABS) and method.gp is not None
    gp, theta = method.gp, method.theta
    acquisition = MPDAcquisition(gp, theta)
    z, _ = maximize_in_box(acquisition, theta, bo.acquisition_box, bo.sigma, 16,
                           np.random.default_rng(seed))
    span = 1.2 * max(bo.acquisition_box, float(np.abs(gp.X - theta).max()))
    g0, g1 = np.meshgrid(np.linspace(theta[0] - span, theta[0] + span, 60),
                         np.linspace(theta[1] - span, theta[1] + span, 60))
    grid = np.stack([g0.ravel(), g1.ravel()], 1)
    mean, _ = gp.predict(grid)
    critic_grad = gp.mean.gradient(theta)
    posterior_grad = gp.gradient_posterior(theta).mean
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    contour = ax.contourf(g0, g1, mean.reshape(g0.shape), levels=30, cmap="viridis")
    fig.colorbar(contour, ax=ax, label="posterior mean of J (discounted, scaled)")
    ax.scatter(gp.X[:, 0], gp.X[:, 1], s=12, c="white", edgecolors="k", label="GP data")
    for vec, color, label in ((critic_grad, "tab:orange", "critics' gradient ∇m_θ(θ)"),
                              (posterior_grad, "tab:red", "posterior gradient μ′(θ)")):
        norm = float(np.linalg.norm(vec))  # directions at a common length; norms in the legend
        tip = theta + 0.5 * span * vec / max(norm, 1e-12)
        ax.annotate("", (tip[0], tip[1]), (theta[0], theta[1]),
                    arrowprops={"arrowstyle": "->", "color": color, "lw": 2.5})
        ax.plot([], [], color=color, lw=2.5, label=f"{label}, norm {norm:.2f}")
    ax.scatter([theta[0]], [theta[1]], marker="*", s=250, c="white", edgecolors="k",
               label="center θ")
    ax.scatter([z[0]], [z[1]], marker="X", s=150, c="tab:pink", edgecolors="k",
               label="next query (MPD)")
    ax.set(xlabel="weight on sin θ", ylabel="weight on θ̇",
           title="ABS on Pendulum, 2-parameter policy")
    ax.legend(fontsize=7, loc="lower left")
    return save_figure(fig, out)
