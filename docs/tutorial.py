# %% [markdown]
# # Tutorial: your own plant, from record to Bode plot
#
# A three-mass chain with two forces and three accelerometers (not the paper's plant):
# simulate an identification record, identify the inertance and the bias, build the compliance,
# design the LQG controller with G_bp, certify it, close it around the true plant, track
# commands with biased accelerometers and plot the sensitivities.  This file is a jupytext
# "percent" script: `jupytext --to notebook docs/tutorial.py` makes it a notebook, and
# `tests/test_tutorial.py` runs it as it is.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402

OUT = os.environ.get("WORKBENCH_TUTORIAL_OUT", ".")

# %% [markdown]
# ## The plant: masses in a line, forces on the outer two, sampled at 500 Hz

# %%
plant = wb.chain_plant(masses=[1.0, 2.0, 1.5], springs=[3.0, 1.0, 1.5],
                       dampers=[0.15, 0.05, 0.075], F=[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
                       ts=2e-3)
print(plant)

# %% [markdown]
# ## Identification: white force, accelerometers with biases of 1, 2 and -1.5 m/s²

# %%
data = wb.simulate_experiment(plant, duration=30.0, seed=11, bias=[1.0, 2.0, -1.5])
model = wb.identify_inertance(data.u, data.y_acc, plant.ts, order=6, block_rows=15)
print(model)
print("pole error", wb.pole_error(model, plant), "rad/s")
assert np.abs(model.v - [1.0, 2.0, -1.5]).max() < 1e-6

# %% [markdown]
# ## Compliance, design, certificate

# %%
comp = wb.compliance_from_inertance(model, method="continuous")
design = wb.design_lqg(model, comp)
cert = wb.certify_design(design, plant)
print(cert)
assert cert.certified

# %% [markdown]
# ## The loop with the true plant: a constant bias has no effect on the position

# %%
loop = wb.close_loop(plant, design)
print(loop)
commands = [wb.Sinusoid(0.2, 0.05), wb.Sinusoid(0.0, 0.0), wb.Sinusoid(0.3, 0.03)]
run = wb.simulate_tracking(plant, loop, duration=60.0, commands=commands, bias=[1.0, 2.0, -1.5])
print(run)
print("DC gain bias -> position:", np.abs(loop.sensitivity_dc_gains()[1]).max())

# %% [markdown]
# ## Bode plot of the sensitivities
#
# |G_sens,v| below −140 dB is double-precision round-off: the paper's LQG problem has no noise
# on the plant states, so its controller barely feeds the accelerometers back (see
# docs/paper_notes.md §3), and G_bp's zero at z = 1 removes what is left of a constant bias.

# %%
f = np.logspace(-3, np.log10(0.4 / plant.ts), 200)
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), sharex=True, layout="constrained")
for i in range(plant.n_outputs):
    ax[0].semilogx(f, wb.magnitude_db(loop.G_sens_r, f, i, i), label=f"r{i + 1} → e{i + 1}")
    ax[1].semilogx(f, wb.magnitude_db(loop.G_sens_v, f, i, i), label=f"v{i + 1} → y_pos{i + 1}")
ax[0].set(title="G_sens,r (tracking error)", xlabel="Hz", ylabel="dB")
ax[1].set(title="G_sens,v (bias to position)", xlabel="Hz")
for a in ax:
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
fig.savefig(os.path.join(OUT, "tutorial_bode.png"), dpi=90)
