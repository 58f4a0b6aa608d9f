"""Figures as PNG: the sensor field and activation matrices of the bank."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from cavebank.bank import activation  # noqa: E402


def plot_activations(ds: xr.Dataset, indices: list[int], path: str | Path) -> Path:
    """Plot the field and the activation matrices B(D_S) of some bank hypotheses.

    Parameters
    ----------
    ds : xarray.Dataset
        A bank (:func:`cavebank.bank.open_bank`).
    indices : list of int
        Hypothesis indices to show, one panel each (time down, sensors across,
        along-line sensors first, then the perpendicular line).
    path : str or Path
        PNG file to write.
    """
    line = ds["sensor_line"].values
    order = np.argsort(line != "along", kind="stable")
    n_along = int((line == "along").sum())
    fig, axes = plt.subplots(1, len(indices) + 1, figsize=(3.2 * (len(indices) + 1), 4.8),
                             constrained_layout=True)
    ax = axes[0]
    for name, marker in (("along", "s"), ("perpendicular", "o")):
        m = line == name
        ax.scatter(ds["sensor_x"].values[m], ds["sensor_y"].values[m], s=8, marker=marker,
                   label=f"{name} ({int(m.sum())})")
    ax.set_aspect("equal")
    ax.set_xlabel("x along the guiding line (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"field {ds.attrs.get('layout', '')}")
    ax.legend(fontsize=7, loc="lower left")
    dt = float(ds.attrs.get("dt_s", 0.1))
    for ax, i in zip(axes[1:], indices, strict=True):
        b = activation(ds, i)[:, order]
        ax.imshow(b, aspect="auto", interpolation="nearest", cmap="Greys",
                  extent=(0, b.shape[1], b.shape[0] * dt, 0))
        ax.axvline(n_along, color="tab:red", lw=0.8)
        h = ds.isel(hypothesis=i)
        ax.set_title(f"{h.type.item()} ARC {h.arc.item()} cat17 {int(h.cat17)}\n"
                     f"d={int(h.direction):+d} v={float(h.speed):g} m/s "
                     f"a={float(h.angle):g} deg o={float(h.offset):g} m", fontsize=8)
        ax.set_xlabel("sensor (along | perpendicular)")
        ax.set_ylabel("time from first activation (s)")
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
