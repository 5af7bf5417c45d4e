"""A small sweep with error bars: 3 values of the normal restitution eps, 4 replicas each.

Runs against a roughgas server (``--url``, else $ROUGHGAS_URL, else http://127.0.0.1:8000; the
token from $ROUGHGAS_API_TOKEN when the server wants one), waits for the sweep with a progress
bar, plots every parameter point (replica mean with its standard-error band, both theories,
the residual against the consistent theory) into a PNG, and exports the curves with their
provenance to Parquet::

    roughgas-server &                                   # or any server you can reach
    python examples/sweep_with_error_bars.py --out results/

The notebook sweep_with_error_bars.ipynb has the same cells.  Small N and a short run keep it
to a few seconds on a laptop; raise them for physics.
"""
# %% [setup]
import argparse
import os
from pathlib import Path

import roughgas

parser = argparse.ArgumentParser(description="a small sweep with error bars")
parser.add_argument("--url", default=os.environ.get("ROUGHGAS_URL", roughgas.DEFAULT_URL))
parser.add_argument("--out", default=".", help="folder for the PNG and the Parquet file")
args, _ = parser.parse_known_args()  # (a notebook kernel passes arguments of its own)
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %% [submit and wait]
client = roughgas.Client(args.url)
sweep = client.submit(eps=[0.9, 0.8, 0.7], mu=0.2, beta0=0.5, replicas=4, seed=2024,
                      n_particles=300, tau_max=50.0, samples=30, equilibration=20.0,
                      label="example: sweep with error bars")
print(f"sweep {sweep.id}: {sweep.jobs_new} new jobs, {sweep.jobs_reused} reused")
sweep.wait(progress=True, timeout=600)

# %% [combine the replicas]
for point in sweep.points():
    T = point.band("T")
    d = point.deviation("T")  # simulation / consistent theory - 1
    print(f"{point.label()}: T(tau={point.tau[-1]:g}) = {T.mean[-1]:.4g} +- {T.se[-1]:.2g} "
          f"(SE of {point.n_replicas}), {100 * d.mean[-1]:+.1f} +- {100 * d.se[-1]:.1f} % "
          "from the consistent theory")

# %% [plot with error bars]
png = out / "sweep_with_error_bars.png"
sweep.plot(path=str(png))  # theory="paper" for the residuals against the paper's theory
print(f"wrote {png}")

# %% [export]
parquet = sweep.to_parquet(out / "sweep_with_error_bars.parquet")
print(f"wrote {parquet}")
df = sweep.curves()
print(df.groupby(["eps", "tau"])["T"].agg(["mean", "sem"]).tail())
client.close()
