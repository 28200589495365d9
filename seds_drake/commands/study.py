"""``seds-drake study TOPIC``: measurements of a trained model that explain its behaviour.

Topics:

- ``jerk-map``: |v|, |a|, |j| of the scaled DS over the plane of the
  demonstrations' starts, the jerk split into its weight-transition and
  frozen-weight parts (:mod:`seds_drake.jerk_study`), and the same maps with
  the speed limit of :mod:`seds_drake.speed_limit`; writes two PNGs and a JSON.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("study", help="measure a trained model (see 'study -h' for topics)")
    topics = parser.add_subparsers(dest="topic", metavar="TOPIC")
    topics.required = True
    jerk = topics.add_parser(
        "jerk-map",
        help="|v|, |a|, |j| over the demonstrations' plane and what makes the jerk large",
    )
    jerk.add_argument("--model", type=Path, required=True, help="SEDS model file (.npz)")
    jerk.add_argument("--scale", type=float, default=5.0, help="speed factor s (thesis: 5)")
    jerk.add_argument(
        "--data",
        default="synthetic",
        help="the model's demonstrations: synthetic | lasa:NAME | lpvds:PATH (default synthetic)",
    )
    jerk.add_argument("--data-dir", default=None)
    jerk.add_argument(
        "--max-speed",
        default="demos",
        help="speed limit of the limited maps in data units/s: a number, 'demos' (the "
        "demonstrations' top speed times the scale, default) or 'none'",
    )
    jerk.add_argument("-n", type=int, default=161, help="grid points along the longer side")
    jerk.add_argument("--margin", type=float, default=0.05, help="border around the data")
    jerk.add_argument(
        "--threshold", type=float, default=1000.0, help="|j| counted as a spike (default 1000)"
    )
    jerk.add_argument("--out", type=Path, default=Path("report/jerk_map"), help="output folder")
    jerk.set_defaults(func=_jerk_map)


def _max_speed(text: str, top_speed: float, scale: float) -> float | None:
    if text == "none":
        return None
    if text == "demos":
        return top_speed * scale
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--max-speed must be a number, 'demos' or 'none', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"--max-speed must be > 0, got {text}")
    return value


def _jerk_map(args: argparse.Namespace) -> int:
    import numpy as np

    from seds_drake import jerk_study as J
    from seds_drake.data import load_training_data
    from seds_drake.provenance import provenance
    from seds_drake.seds import SEDS
    from seds_drake.speed_limit import speed_limited_derivatives
    from seds_drake.validation import as_scale

    scale = as_scale(args.scale, "--scale")
    model = SEDS.load(args.model)
    ds = load_training_data(args.data, args.data_dir)
    if ds.x.shape[1] != model.n_features_in_:
        raise ValueError(
            f"--data has {ds.x.shape[1]}-D positions, the model is {model.n_features_in_}-D"
        )
    top_speed = float(np.linalg.norm(ds.x_dot, axis=1).max())
    max_speed = _max_speed(args.max_speed, top_speed, scale)
    demos = [x + model.attractor_ for x, _ in ds.demos()]
    jmap = J.jerk_map(model, demos, scale, max_speed, n=args.n, margin=args.margin)
    summary = J.jerk_map_summary(jmap, args.threshold)
    data = np.vstack(demos)
    on_data = {"unlimited": J.split_summary(J.jerk_split(model, data, scale))}
    if max_speed is not None:
        limited = speed_limited_derivatives(model, data, 3, scale, max_speed)
        names = ("velocity", "acceleration", "jerk")
        norms = [float(np.linalg.norm(d, axis=1).max()) for d in limited]
        on_data["limited"] = {"max": dict(zip(names, norms, strict=True))}
    results = {
        **provenance(args.argv),
        "model": str(args.model),
        "data": args.data,
        "demonstrations_top_speed": top_speed,
        **summary,
        "on_demonstrations": on_data,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    J.plot_jerk_map(jmap, args.out / "jerk_map.png")
    written = [args.out / "jerk_map.png"]
    if max_speed is not None:
        J.plot_jerk_map(jmap, args.out / "jerk_map_limited.png", limited=True)
        written.append(args.out / "jerk_map_limited.png")
    (args.out / "jerk_map.json").write_text(json.dumps(results, indent=2))
    written.append(args.out / "jerk_map.json")
    _print_summary(results, max_speed)
    for path in written:
        print(f"wrote {path}")
    return 0


def _print_summary(results: dict, max_speed: float | None) -> None:
    columns = ["speed", "acceleration", "jerk", "mixture", "transitions"]
    heads = ["|v|", "|a|", "|j|", "|j_A|", "|j_h|"]
    if max_speed is not None:
        columns += ["limited_speed", "limited_acceleration", "limited_jerk"]
        heads += ["lim |v|", "lim |a|", "lim |j|"]
    print(
        f"scale {results['scale']:g}, {results['points']} points on the plane of the "
        f"demonstrations' starts (top demonstrated speed {results['demonstrations_top_speed']:.3g}"
        + (f", limit {max_speed:.3g}" if max_speed is not None else ", no limit")
        + "); largest values by distance to the data:"
    )
    print(f"{'distance':>13}{'points':>8}" + "".join(f"{h:>10}" for h in heads))
    for band in results["by_data_distance"]:
        low, high = band["distance_m"]
        if high is None:
            label = f">{100 * low:.0f} cm"
        else:
            label = f"{100 * low:.0f}-{100 * high:.0f} cm"
        cells = "".join(
            f"{band[c]['max']:>10.4g}" if band[c]["max"] is not None else f"{'-':>10}"
            for c in columns
        )
        print(f"{label:>13}{band['points']:>8}{cells}")
    data = results["on_demonstrations"]["unlimited"]["max"]
    keys = ("velocity", "acceleration", "jerk", "mixture", "transitions")
    line = "  ".join(f"{h} {data[k]:.4g}" for h, k in zip(heads, keys, strict=False))
    print(f"on the demonstrations: {line}")
    spikes = results["spikes"]
    print(
        f"|j| > {spikes['threshold']:g} on {100 * spikes['share_of_points']:.1f} % of the plane; "
        f"there |j_h|/|j| has median {spikes['transitions_share']['median']:.3g} and |j_A| is at "
        f"most {spikes['mixture']['max']:.4g}; median distance "
        f"{100 * spikes['data_distance_m']['median']:.1f} cm from the data and "
        f"{spikes['gaussian_distance']['median']:.2g} standard deviations from every Gaussian; "
        f"second largest weight median {spikes['second_weight']['median']:.2g} "
        f"(elsewhere {spikes['second_weight_elsewhere']['median']:.2g})"
        if spikes["points"]
        else f"|j| stays below {spikes['threshold']:g} everywhere on the plane"
    )
