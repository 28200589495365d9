"""``seds-drake jerk-spikes``: acceleration/jerk spike ratios with and without bounds (4.4)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types
    from seds_drake.commands.train import add_data_options

    p = sub.add_parser("jerk-spikes", help="jerk/acceleration spike ratios near Gaussians (4.4)")
    add_data_options(p)
    p.add_argument("--components", type=int, default=15, help="number of Gaussians K")
    p.add_argument("--alpha", type=_types.positive, default=1e-3, help="lower bound (data units^2)")
    p.add_argument("--edge", type=_types.positive, default=1e-3,
                   help="cube edge (data units; 1 mm = 1e-3 m)")
    p.add_argument("--solver", default=None,
                   help="training solver: em, ipopt, snopt or nlopt (default: the objective's)")
    p.add_argument("--max-iterations", type=int, default=500, help="solver iteration limit")
    p.add_argument("--png", type=Path, default=Path("jerk_spikes.png"),
                   help="the plot of |jerk| over the slice (PNG)")
    p.add_argument("--json", type=Path, default=None,
                   help="also write the numbers here (JSON; default: none)")
    p.add_argument("--half-width", type=_types.positive, default=None,
                   help="half side of the plotted slice, > 0 (default 20 cube edges)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import warnings

    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.commands.train import load_data
    from seds_drake.core.jsonio import write_json
    from seds_drake.core.provenance import provenance
    from seds_drake.ds.seds import SEDS
    from seds_drake.reporting.jerk_plots import plot_jerk_slices
    from seds_drake.studies.jerk_study import spike_ratios
    from seds_drake.training import EigenvalueBounds, fit_seds

    check_writable(args.png, args.json)
    ds = load_data(args)
    kw = {"max_iterations": args.max_iterations}
    if args.solver:
        kw["solver"] = args.solver
    models, out = {}, {}
    bounded = EigenvalueBounds.from_alpha(args.alpha)
    cases = (("no bounds", None), (f"alpha={args.alpha:g}", bounded))
    for label, bounds in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = fit_seds(ds.x, ds.x_dot, n_components=args.components,
                           eigenvalue_bounds=bounds, **kw)
        model = SEDS.from_gmm(res.priors, res.means, res.covariances)
        models[label] = model
        out[label] = spike_ratios(model, edge=args.edge)
        # The ratios mean little for a model that does not fit the data.
        out[label]["train_velocity_mse"] = float(res.info.mse)
        print(f"{label:>14}: max|acc|/min|acc| {out[label]['acc_ratio']:.4g}   "
              f"max|jerk|/min|jerk| {out[label]['jerk_ratio']:.4g}   "
              f"(largest of {args.components} cubes of edge {args.edge:g}; "
              f"training velocity MSE {res.info.mse:.4g})")
    half_width = 20 * args.edge if args.half_width is None else args.half_width
    with Outputs() as outputs:
        png = outputs.save(args.png, lambda p: plot_jerk_slices(
            models, p, half_width, unit=getattr(ds, "units", None)))
        print(f"wrote {png}")
        if args.json:
            result = {**provenance(args.argv), **out}
            print(f"wrote {outputs.save(args.json, lambda p: write_json(p, result))}")
    return 0
