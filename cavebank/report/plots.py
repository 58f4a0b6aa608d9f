"""Figures as PNG: the sensor field and activation matrices of the bank."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from cavebank.forward.bank import activation  # noqa: E402


def plot_activations(ds: xr.Dataset, indices: list[int], path: str | Path) -> Path:
    """Plot the field and the activation matrices B(D_S) of some bank hypotheses.

    Parameters
    ----------
    ds : xarray.Dataset
        A bank (:func:`cavebank.forward.bank.open_bank`).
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


def plot_crossing(url: str, movement: dict, path: str | Path, margin_s: float = 5.0) -> Path:
    """Plot what the sensors reported during one logged movement.

    Left: every report in the window as a dot (time across, sensor down), so the sparse,
    irregular sampling shows. Right: |B| of three sensors against time, each relative to
    its own median of the window, at its own report times.

    Parameters
    ----------
    url : str
        Archive.
    movement : dict
        A movement-log row (``t_enter``, ``t_exit``, ``object``, ...).
    path : str or Path
        PNG file to write.
    """
    import datetime as dt

    from cavebank.readings.archive import read_day, sensor_ids

    t_enter, t_exit = (movement["t_enter"].value, movement["t_exit"].value)
    day = dt.date.fromisoformat(str(movement["t_enter"].date()))
    t, s, xyz = read_day(url, day)
    lo, hi = t_enter - int(margin_s * 1e9), t_exit + int(margin_s * 1e9)
    w = (t >= lo) & (t <= hi)
    t, s, mag = (t[w] - t_enter) / 1e9, s[w], np.linalg.norm(xyz[w], axis=1)
    ids = np.array(sensor_ids(url))
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    a.scatter(t, s, s=2, c="k")
    a.set_xlabel("time from entry (s)")
    a.set_ylabel("sensor index (along 0-67, perpendicular 68-120)")
    a.set_title(f"{len(t):,} reports: {movement['object']} d={movement['direction']:+d} "
                f"v={movement['speed']:.1f} m/s")
    for name in ("L020", "L034", "P020"):
        j = int(np.flatnonzero(ids == name)[0])
        m = s == j
        if m.any():
            b.plot(t[m], mag[m] - np.median(mag[m]), ".-", ms=3, lw=0.6, label=name)
    b.set_xlabel("time from entry (s)")
    b.set_ylabel("|B| - median (nT)")
    b.set_title("magnitude at each sensor's own report times")
    b.legend(fontsize=8)
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
