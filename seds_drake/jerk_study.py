"""Jerk-spike study (thesis 4.4, Fig. 4.3-4.5): how abruptly acceleration and jerk change.

For every Gaussian mean, a grid of points filling a cube of edge ``edge``
(1 mm in the thesis, i.e. a 1 mm^3 volume) centred on the mean is
evaluated with the model's exact time derivatives (``SEDS.derivatives``,
(4.21)-(4.27)); the ratio max |jerk| / min |jerk| over the cube (and the
same for acceleration) measures how abruptly the reference changes for a
tiny change of state.  An ill-conditioned Sigma_xx gives large ratios; the
eigenvalue bounds (4.33)-(4.34) are meant to remove them.
"""

from __future__ import annotations

import numpy as np


def cube_grid(center, edge: float, n_per_axis: int = 5) -> np.ndarray:
    """Points of a regular grid filling a cube of edge ``edge`` centred on ``center``.

    Parameters
    ----------
    center : array of shape (d,)
    edge : float > 0
        Edge length (data units); 1e-3 m gives the thesis's 1 mm^3.
    n_per_axis : int >= 2

    Returns
    -------
    array of shape (n_per_axis**d, d)
    """
    center = np.asarray(center, dtype=float)
    if center.ndim != 1 or not np.all(np.isfinite(center)):
        raise ValueError("center must be a finite 1-D array")
    if not edge > 0:
        raise ValueError(f"edge must be > 0, got {edge}")
    if int(n_per_axis) < 2:
        raise ValueError(f"n_per_axis must be >= 2, got {n_per_axis}")
    ticks = np.linspace(-0.5 * edge, 0.5 * edge, int(n_per_axis))
    mesh = np.meshgrid(*([ticks] * center.size), indexing="ij")
    return center + np.stack([m.ravel() for m in mesh], axis=1)


def spike_ratios(model, edge: float = 1e-3, n_per_axis: int = 5, scale: float = 1.0) -> dict:
    """Largest max/min ratios of |acceleration| and |jerk| over a cube around each mean.

    Parameters
    ----------
    model : seds_drake.seds.SEDS (fitted)
    edge : float
        Cube edge in data units (thesis: 1 mm).
    n_per_axis : int
        Grid points per axis of the cube.
    scale : float
        Speed factor s of the DS (the n-th derivative scales as s^n; ratios do not).

    Returns
    -------
    dict with ``acc_ratio`` and ``jerk_ratio`` (largest over Gaussians),
    ``acc_ratio_per_gaussian`` and ``jerk_ratio_per_gaussian`` (K,) and
    ``worst_gaussian`` (index of the largest jerk ratio).
    """
    means = np.asarray(model.means_, dtype=float)
    d = model.n_features_in_
    acc_r, jerk_r = [], []
    tiny = np.finfo(float).tiny
    for mu in means[:, :d]:
        pts = cube_grid(mu, edge, n_per_axis)
        der = model.derivatives(pts, order=3, scale=scale)
        a = np.linalg.norm(der[1], axis=1)
        j = np.linalg.norm(der[2], axis=1)
        acc_r.append(float(a.max() / max(a.min(), tiny)))
        jerk_r.append(float(j.max() / max(j.min(), tiny)))
    acc_r, jerk_r = np.array(acc_r), np.array(jerk_r)
    return {
        "acc_ratio": float(acc_r.max()),
        "jerk_ratio": float(jerk_r.max()),
        "acc_ratio_per_gaussian": acc_r.tolist(),
        "jerk_ratio_per_gaussian": jerk_r.tolist(),
        "worst_gaussian": int(np.argmax(jerk_r)),
    }


def jerk_slice(model, center, half_width: float, n: int = 121, axes=(0, 1)) -> tuple:
    """|jerk| over a square slice of the workspace through ``center`` (Fig. 4.3b).

    Parameters
    ----------
    model : fitted SEDS
    center : array of shape (d,)
    half_width : float
        Half the side of the square (data units).
    n : int
        Grid points per side.
    axes : (int, int)
        The two coordinates spanned by the slice; the others stay at ``center``.

    Returns
    -------
    u, v : arrays of shape (n,), coordinates along the two axes
    jerk : array of shape (n, n), |jerk|, ``jerk[i, j]`` at (u[j], v[i])
    """
    center = np.asarray(center, dtype=float)
    u = center[axes[0]] + np.linspace(-half_width, half_width, n)
    v = center[axes[1]] + np.linspace(-half_width, half_width, n)
    U, V = np.meshgrid(u, v)
    pts = np.repeat(center[None, :], U.size, axis=0)
    pts[:, axes[0]] = U.ravel()
    pts[:, axes[1]] = V.ravel()
    der = model.derivatives(pts, order=3)
    return u, v, np.linalg.norm(der[2], axis=1).reshape(n, n)


def plot_jerk_slices(models: dict, path, half_width: float, n: int = 121) -> None:
    """PNG of log10 |jerk| over a slice through each model's worst Gaussian mean.

    Parameters
    ----------
    models : dict label -> fitted SEDS
    path : output file
    half_width : float
        Half side of each slice (data units).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, len(models), figsize=(5 * len(models), 4.2), squeeze=False)
    for ax, (label, model) in zip(axs[0], models.items(), strict=True):
        worst = spike_ratios(model)["worst_gaussian"]
        center = model.means_[worst, : model.n_features_in_]
        u, v, j = jerk_slice(model, center, half_width, n)
        im = ax.pcolormesh(u, v, np.log10(np.maximum(j, 1e-300)), shading="auto")
        ax.plot(center[0], center[1], "w+", ms=10)
        ax.set_title(f"{label}: log10 |jerk| near Gaussian {worst}")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
