"""``seds-drake random-starts``: reach from many random arm configurations; all must converge.

Writes the summary (JSON) and three pictures: histograms of the final error
and of the convergence time, and the start positions in the robot frame
coloured by outcome.

The starts are drawn in the model's own start region (recorded in its file,
grown by 5 cm) towards its attractor, or in ``--box`` (robot frame, m); a
model that records no region falls back to the built-in synthetic set's box
with a warning (:func:`seds_drake.diagrams.studies.start_box`).  A scenario of
your own (``--scenario-file/--scenario-name/--scenario-text``) gives the runs'
``config``, and its ``duration`` and ``target`` when it sets them; the options
given on the command line win over it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: The longest default --duration (at --scale below 20 / this); a longer run needs --duration.
MAX_DEFAULT_DURATION_S = 600.0


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types
    from seds_drake.commands._parallel_options import add_parallel_options, add_runs_option
    from seds_drake.commands._scenario_options import add_scenario_options, finite

    parser = sub.add_parser(
        "random-starts", help="closed-loop reaching from random start configurations",
        description="Reach from random start positions in the model's own start region "
        "(or --box) and check that every run converges. Exit status 1 when a reachable "
        "start did not converge.",
    )
    parser.add_argument("--model", type=Path, required=True,
                        help="SEDS model file (.npz, in metres; required)")
    parser.add_argument("-n", type=int, default=200, help="number of runs (default 200)")
    parser.add_argument("--index", type=_types.seed, nargs="+", default=None, metavar="I",
                        help="run only these starts (start I is the same as in a study of "
                        "more than I runs) instead of starts 0 to n - 1")
    parser.add_argument("--scale", type=_types.positive, default=None,
                        help=f"motion-generator scale, > 0 (default {DEFAULT_SCALE:g}, or the "
                        "scenario's config.scale; the guide's studies also use 1 and 5)")
    parser.add_argument("--duration", type=_types.positive, default=None,
                        help="simulated seconds per run (default: the scenario's duration if it "
                        "sets one, else max(6, 20 / scale) s, the time the slowest starts "
                        f"need, at most {MAX_DEFAULT_DURATION_S:g} s)")
    parser.add_argument("--seed", type=_types.seed, default=0,
                        help="seed of the starts; start i is drawn from the stream (seed, i) "
                        "(default 0)")
    parser.add_argument("--box", type=finite, nargs=6, default=None,
                        metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                        help="draw the start positions uniformly in this box: robot frame, m "
                        "(default: the model's own start region grown by 5 cm; a model file "
                        "that records none: the synthetic set's, with a warning)")
    parser.add_argument(
        "--max-speed",
        default=None,
        help="speed limit of the motion generator, m/s: a number, 'arm' (the absolute TCP "
        "speed at which random starts stay within the arm's velocity limits, "
        "seds_drake.diagrams.studies.RANDOM_START_MAX_SPEED_M_S = 0.35 m/s), 'demos' (the "
        "built-in demonstrations' top speed times --scale; default, or the scenario's "
        "config.max_speed) or 'none' (from the command line only)",
    )
    parser.add_argument("--max-acceleration", type=_types.positive, default=None,
                        help="bound of the motion generator's frozen acceleration, m/s^2, beside "
                        "--max-speed (docs/design/speed-limit.md: the sent acceleration is "
                        "measured, not bounded; default: none, or the scenario's)")
    parser.add_argument("--max-jerk", type=_types.positive, default=None,
                        help="bound of its frozen jerk, m/s^3 (as --max-acceleration; default: "
                        "none, or the scenario's)")
    parser.add_argument(
        "--temperature",
        default=None,
        help="gating temperature beta in (0, 1] the model is evaluated with, h_k ~ "
        "(pi_k N_k)^beta (the same Gaussians and stability proof, transitions 1 / beta times "
        "as wide): a number, 'smooth' (seds_drake.diagrams.studies.RANDOM_START_TEMPERATURE "
        "= 0.1, or the model's own if lower; default, or the scenario's config.temperature), "
        "or 'model' (the model file's own) (docs/design/motor-limits.md)",
    )
    parser.add_argument(
        "--joint-speed",
        default=None,
        help="speed limit of the joint references as a fraction of the URDF's joint velocity "
        "limits: a number > 0, 'arm' (seds_drake.diagrams.studies."
        "RANDOM_START_JOINT_SPEED_FRACTION = 0.8; default, or the scenario's "
        "config.joint_speed_fraction) or 'none'",
    )
    parser.add_argument(
        "--null-space-speed",
        default=None,
        help="saturation of the null-space pull K (q_nominal - q) per joint, rad/s: a number "
        "> 0 (default seds_drake.diagrams.studies.RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S = 2.5, "
        "or the scenario's config.null_space_max_speed) or 'none' (the thesis's linear PD "
        "(5.6)) (docs/design/joint-limits.md)",
    )
    parser.add_argument(
        "--obstacle-speed",
        default=None,
        help="with obstacles: the speed limit on a grown obstacle surface, m/s, blended to "
        "--max-speed where the modulation ends: a number > 0 (default seds_drake.diagrams."
        "studies.RANDOM_START_OBSTACLE_SPEED_M_S = 0.5, or the scenario's config.obstacle_speed) "
        "or 'none' (--max-speed everywhere) (docs/design/obstacles.md)",
    )
    parser.add_argument(
        "--joint-limit-floor",
        type=_types.positive,
        default=None,
        help="the null-space projector's joint weight at a joint limit, in (0, 1] (default "
        "seds_drake.diagrams.studies.RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR = 1, no weighting, or "
        "the scenario's config.joint_limit_weight_floor; the scenarios' is 0.01) "
        "(docs/design/joint-limits.md)",
    )
    parser.add_argument(
        "--null-space-posture",
        choices=("branch", "default", "other-branch"),
        default="branch",
        help="each run's null-space posture target: 'branch' (default) the IK solution at "
        "the target nearest the start configuration, 1 mrad inside the joint limits, so the "
        "null-space pull vanishes at the target in the arm's own IK branch; 'default' the "
        "config's null_space_nominal, else the thesis's (5.9), which stalls a few starts "
        "short of the target; 'other-branch' the first for a start in another IK branch "
        "than the second's, else the second (docs/design/joint-limits.md)",
    )
    parser.add_argument("--out", type=Path, default=Path("report/random_starts.json"),
                        help="summary (JSON; default report/random_starts.json)")
    parser.add_argument("--images", type=Path, default=None,
                        help="folder of the pictures (default: beside --out)")
    parser.add_argument("--signals", type=Path, default=None, metavar="DIR",
                        help="also write each simulated run's logged signals, with the smallest "
                        "singular value of the TCP's position Jacobian along it "
                        "(task_sigma_min), to DIR/run_<index>.npz; runs already in the --runs "
                        "file are not simulated again and write none (to look into a few runs "
                        "tick by tick: --index I ... with a new --out)")
    add_runs_option(parser, "--out with the suffix .jsonl")
    add_parallel_options(parser)
    add_scenario_options(parser, "random-starts takes its config, and its duration and target "
                         "when it sets them (the command-line options win)")
    parser.set_defaults(func=run)


#: The default --scale of random-starts.
DEFAULT_SCALE = 2.0


def default_duration(scale: float) -> float:
    """Simulated seconds per random start at ``scale``: max(6, 20 / scale).

    With both speed limits the slowest starts (where the model's flow is slow)
    take up to about 4.5 s at scale 5, 8 s at scale 2 and 15 s at scale 1.

    Raises
    ------
    ValueError
        Naming ``--duration`` when that is longer than
        :data:`MAX_DEFAULT_DURATION_S` (a tiny scale), or ``--scale`` when
        ``scale`` is not a finite number > 0.
    """
    from seds_drake.core.validation import as_scale

    duration = max(6.0, 20.0 / as_scale(scale, "--scale"))
    if not duration <= MAX_DEFAULT_DURATION_S:
        raise ValueError(
            f"at --scale {scale:g} the default duration max(6, 20 / scale) is {duration:.3g} s "
            f"per run, beyond the {MAX_DEFAULT_DURATION_S:g} s a default may be; give "
            "--duration (simulated seconds per run) if you mean it"
        )
    return duration


def max_speed_of(text: str, scale: float) -> float | None:
    """The speed limit ``--max-speed`` names at ``scale``, m/s (None: off)."""
    from seds_drake.commands._choices import number_or_named
    from seds_drake.diagrams import studies

    return number_or_named(text, "--max-speed", {
        "arm": lambda: studies.RANDOM_START_MAX_SPEED_M_S,
        "demos": lambda: studies.demonstrations_top_speed() * scale,
        "none": lambda: None,
    })


def joint_speed_of(text: str) -> float | None:
    """The joint speed fraction ``--joint-speed`` names (None: off)."""
    from seds_drake.commands._choices import number_or_named
    from seds_drake.diagrams import studies

    return number_or_named(text, "--joint-speed", {
        "arm": lambda: studies.RANDOM_START_JOINT_SPEED_FRACTION,
        "none": lambda: None,
    })


def temperature_of(text: str, model) -> float | None:
    """The gating temperature ``--temperature`` names for ``model`` (None: the model's own).

    'smooth' is :data:`~seds_drake.diagrams.studies.RANDOM_START_TEMPERATURE`, or the
    model's own temperature if that is lower (None: the model's); with ``model`` None
    (the options checked before the model is loaded) it is 'smooth' as given.
    """
    from seds_drake.diagrams import studies

    if text == "model":
        return None
    if text == "smooth":
        if model is None:
            return text
        own = float(model.temperature)
        return None if own <= studies.RANDOM_START_TEMPERATURE else studies.RANDOM_START_TEMPERATURE
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--temperature must be a number in (0, 1], 'smooth' or 'model', "
                         f"got {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise ValueError(f"--temperature must be in (0, 1], got {text}")
    return value


def _base_config():
    """The random starts' default configuration (scale 2, references up to jerk, joint limit,
    the null-space pull saturated, the joint-limit weights' floor and the obstacle speed; the
    TCP limit, 'demos' at the run's scale, is set by :func:`_settings`, which also drops the
    obstacle speed when there are no obstacles)."""
    from seds_drake.diagrams import studies
    from seds_drake.diagrams.reaching import ReachingConfig

    return ReachingConfig(
        scale=DEFAULT_SCALE, reference_orders=3, max_speed=None,
        joint_speed_fraction=studies.RANDOM_START_JOINT_SPEED_FRACTION,
        null_space_max_speed=studies.RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S,
        joint_limit_weight_floor=studies.RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR,
        obstacle_speed=studies.RANDOM_START_OBSTACLE_SPEED_M_S)


def _settings(args: argparse.Namespace):
    """The runs' config, duration (None: the default), target (None: the model's) and the
    ``--temperature`` to set once the model is loaded (None: the config's)."""
    from seds_drake.commands._scenario_options import given, scenario_of
    from seds_drake.diagrams.scenarios import Scenario

    config, duration, target = _base_config(), None, None
    if given(args):
        base = Scenario("random-starts", "random starts", config, duration=1.0)
        scenario, fields = scenario_of(args, base)
        config = scenario.config
        duration = scenario.duration if "duration" in fields else None
        target = scenario.target if "target" in fields else None
    scale = config.scale if args.scale is None else args.scale
    changes = {"scale": scale}
    if args.max_speed is not None:
        changes["max_speed"] = max_speed_of(args.max_speed, scale)
    elif config.max_speed is None:  # the default: demos (a scenario's null too; see --help)
        changes["max_speed"] = max_speed_of("demos", scale)
    for name in ("max_acceleration", "max_jerk"):
        if getattr(args, name) is not None:
            changes[name] = getattr(args, name)
    if args.joint_speed is not None:
        changes["joint_speed_fraction"] = joint_speed_of(args.joint_speed)
    if args.null_space_speed is not None:
        from seds_drake.commands._choices import number_or_named

        changes["null_space_max_speed"] = number_or_named(
            args.null_space_speed, "--null-space-speed", {"none": lambda: None})
    if args.obstacle_speed is not None:
        from seds_drake.commands._choices import number_or_named

        changes["obstacle_speed"] = number_or_named(
            args.obstacle_speed, "--obstacle-speed", {"none": lambda: None})
    if not config.obstacles:  # inert without obstacles: kept out of the runs' keys
        changes["obstacle_speed"] = None
    if args.joint_limit_floor is not None:
        from seds_drake.core.validation import as_number

        changes["joint_limit_weight_floor"] = as_number(
            args.joint_limit_floor, "--joint-limit-floor", minimum=0.0, strict_minimum=True,
            maximum=1.0)
    # The temperature: the option's (checked here), else the scenario's, else 'smooth';
    # 'smooth' depends on the model's own and is set once the model is loaded (run).
    temperature = args.temperature
    if temperature is None and config.temperature is None:
        temperature = "smooth"
    if temperature is not None:
        temperature_of(temperature, None)
    config = config.replace(**changes)
    if args.duration is not None:
        duration = args.duration
    return config, duration, target, temperature


def run(args: argparse.Namespace) -> int:
    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.commands._types import check_duration
    from seds_drake.core.provenance import provenance
    from seds_drake.diagrams.reaching.parameters import joint_limit_weight_floor
    from seds_drake.diagrams.report import write_metrics
    from seds_drake.diagrams.studies import RANDOM_START_TOLERANCE_M, random_start_study
    from seds_drake.ds.seds import SEDS
    from seds_drake.ds.tempered import tempered
    from seds_drake.studies.run_log import check_run_log

    if args.n < 1:
        raise ValueError(f"-n must be >= 1, got {args.n}")
    # Before any work: a typo'd scenario key or a bad value ends the command here.
    config, duration, target, temperature = _settings(args)
    if args.box is not None:
        from seds_drake.diagrams.studies.random_starts import as_box

        as_box(args.box)
    runs = Path(args.runs) if args.runs else args.out.with_suffix(".jsonl")
    if runs.resolve() == args.out.resolve():
        raise ValueError(f"--runs and --out must be different files, both are {runs}")
    check_run_log(runs, "--runs")
    images = args.images if args.images is not None else args.out.parent
    stem = args.out.stem
    pictures = [images / f"{stem}_{name}.png" for name in ("final_error", "convergence_time",
                                                            "starts")]
    if config.obstacles:
        pictures += [images / f"{stem}_{name}.png" for name in ("paths", "streamlines")]
    check_writable(args.out, runs, *pictures)
    check_writable(args.signals, folder=True)
    max_speed, joint_speed, scale = config.max_speed, config.joint_speed_fraction, config.scale
    duration = default_duration(scale) if duration is None else duration
    check_duration(duration, config)
    model = SEDS.load(args.model)
    if temperature is not None:
        config = config.replace(temperature=temperature_of(temperature, model))
    certificate = _certificate(model, args.box, target, config)
    evaluated = tempered(model, config.temperature)  # the flow the runs evaluate
    result = random_start_study(
        model,
        n=args.n,
        seed=args.seed,
        config=config,
        duration=duration,
        progress=True,
        n_jobs=args.n_jobs,
        scheduler=args.scheduler,
        out=runs,
        box=args.box,
        target=target,
        null_space_posture=args.null_space_posture,
        signals_dir=args.signals,
        indices=args.index,
    )
    result.extra.update(max_speed_m_s=max_speed, joint_speed_fraction=joint_speed,
                        scale=scale, duration_s=duration,
                        max_acceleration_m_s2=config.max_acceleration,
                        max_jerk_m_s3=config.max_jerk,
                        null_space_max_speed_rad_s=config.null_space_max_speed,
                        joint_limit_weight_floor=joint_limit_weight_floor(config),
                        obstacle_speed_m_s=config.obstacle_speed if config.obstacles else None,
                        temperature=float(evaluated.temperature),
                        reference_certificate=certificate)
    if config.obstacles:
        from seds_drake.diagrams.obstacles import TCP_RADIUS_M

        result.extra.update(obstacles=[o.to_dict() for o in config.obstacle_field().obstacles],
                            obstacle_margin_m=config.obstacle_margin_m, tcp_radius_m=TCP_RADIUS_M,
                            link_clearance=bool(config.link_clearance))
    limit = "no speed limit" if max_speed is None else f"speed limit {max_speed:.3g} m/s"
    for value, unit in ((config.max_acceleration, "m/s^2"), (config.max_jerk, "m/s^3")):
        limit += "" if value is None else f", frozen bound {value:g} {unit}"
    if joint_speed is not None:
        limit += f", joint speeds {joint_speed:g} of their limits"
    limit += f", null-space posture {args.null_space_posture}"
    if config.null_space_max_speed is not None:
        limit += f", null-space pull at most {config.null_space_max_speed:g} rad/s"
    limit += f", joint-limit weight floor {joint_limit_weight_floor(config):g}"
    if config.obstacles and config.obstacle_speed is not None:
        limit += f", {config.obstacle_speed:g} m/s on a grown obstacle surface"
    limit += f", temperature {result.extra['temperature']:g}"
    print(
        f"scale {scale:g}, {limit}: {result['converged']}/{result['n_runs']} runs within "
        f"{1000 * RANDOM_START_TOLERANCE_M:g} mm after {duration:g} s; "
        f"worst final error {1000 * result['worst_final_error_m']:.2f} mm "
        f"(median {1000 * result['median_final_error_m']:.2f} mm), "
        f"worst convergence time {result['worst_convergence_time_s']:.2f} s "
        f"(median {result['median_convergence_time_s']:.2f} s); "
        f"{result['stopped_by_limit']} stopped by a limit, "
        f"{result['statuses']['unreachable']} unreachable, "
        f"{result['saturated_runs']} with saturated motors; "
        f"{len(result['starts_on_a_joint_limit'])} started with a joint on a limit "
        f"({result['starts_on_a_joint_limit_converged']} of them converged)"
    )
    if config.obstacles:
        print(f"obstacles: {result['tcp_penetrations']} TCP penetrations, "
              f"{result['link_collisions']} link collisions "
              f"{result['link_collisions_by_link'] or ''}; smallest TCP clearance "
              f"{result['min_tcp_clearance_m']} m, smallest link clearance "
              f"{result['min_link_clearance_m']} m")
    for status in ("not_converged", "joint_limit", "diverged", "velocity_limit", "unreachable",
                   "collision"):
        for r in result[status]:
            print(f"run {r['index']} {status.replace('_', ' ')}: {r['reason']}")
    print(f"runs in {runs}")
    summary = {**provenance(args.argv), **result.to_dict()}
    with Outputs() as outputs:
        print(f"wrote {outputs.save(args.out, lambda p: write_metrics(p, summary))}")
        plots = [_plot_final_errors, _plot_convergence_times, _plot_starts]
        if config.obstacles:
            plots += [_plot_paths, lambda r: _plot_streamlines(r, evaluated)]
        for path, plot in zip(pictures, plots, strict=True):
            fig = plot(result)
            print(f"wrote {outputs.figure(fig, path, dpi=120)}")
    reachable = result["n_runs"] - result["statuses"]["unreachable"]
    return 0 if result["converged"] == reachable else 1


def _certificate(model, box, target, config) -> dict | None:
    """The runs' flow's exact maxima over the start box (printed; None with obstacles)."""
    import warnings

    from seds_drake.diagrams.studies.random_start_box import reference_certificate, start_box

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the study warns about the box itself
        starts = start_box(model, box, target)
    certificate = reference_certificate(model, starts, config)
    if certificate is None:
        return None
    units = {"speed_m_s": "m/s", "acceleration_m_s2": "m/s^2", "jerk_m_s3": "m/s^3"}
    peaks = ", ".join(f"{key.split('_')[0]} {certificate[key]:.3g} {unit}"
                      for key, unit in units.items())
    print(f"reference over {certificate['samples']} states of the start box and target: "
          f"largest exact {peaks}")
    for key, ok in certificate["within_bounds"].items():
        if not ok:
            print(f"warning: the reference's {key.split('_')[0]} reaches {certificate[key]:.3g} "
                  f"{units[key]} there, above its bound: a bound on the frozen value does not "
                  "bound what is sent where the flow is sharp; a lower --temperature smooths it "
                  "(docs/design/speed-limit.md)")
    return certificate


def _plot_paths(result: dict):
    from seds_drake.reporting.obstacle_plots import plot_obstacle_paths

    return plot_obstacle_paths(result, result["obstacles"], result["obstacle_margin_m"],
                               result["tcp_radius_m"])


def _plot_streamlines(result: dict, model):
    from seds_drake.reporting.obstacle_plots import plot_streamlines

    return plot_streamlines(model, result["obstacles"], result["obstacle_margin_m"],
                            result["tcp_radius_m"], result["target_m"], scale=1.0)


def _title(result: dict) -> str:
    limit = result.get("max_speed_m_s")
    speed = "no speed limit" if limit is None else f"speed limit {limit:.3g} m/s"
    if result.get("joint_speed_fraction") is not None:
        speed += f", joints {result['joint_speed_fraction']:g} of their limits"
    return (f"{result['n_runs']} random starts, scale {result.get('scale', float('nan')):g}, "
            f"{speed}: {result['converged']} converged")


def _plot_final_errors(result: dict):
    import matplotlib.pyplot as plt
    import numpy as np

    from seds_drake.diagrams.studies import RANDOM_START_TOLERANCE_M

    finals = np.array(result["final_errors_m"], dtype=float)
    finite = 1000 * finals[np.isfinite(finals)]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    if finite.size:
        low = max(finite.min(), 1e-4)
        high = max(finite.max(), 1000 * RANDOM_START_TOLERANCE_M) * 1.2
        ax.hist(finite, bins=np.geomspace(low * 0.8, high, 40), color="tab:blue",
                label=f"runs that finished ({finite.size})")
        ax.set_xscale("log")
    ax.axvline(1000 * RANDOM_START_TOLERANCE_M, color="k", ls="--", lw=1,
               label="5 mm: converged below")
    stopped = int(np.sum(~np.isfinite(finals)))
    ax.set_xlabel("final distance to the target [mm]")
    ax.set_ylabel("number of runs")
    ax.set_title(_title(result) + (f"; {stopped} did not finish" if stopped else ""), fontsize=9)
    ax.legend()
    fig.tight_layout()
    return fig


def _plot_convergence_times(result: dict):
    import matplotlib.pyplot as plt
    import numpy as np

    times = np.array(result["convergence_times_s"], dtype=float)
    finite = times[np.isfinite(times)]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    if finite.size:
        ax.hist(finite, bins=40, color="tab:blue", label=f"runs within 5 mm ({finite.size})")
        ax.legend(fontsize=8)
    ax.set_xlabel("convergence time (within 5 mm for good) [s]")
    ax.set_ylabel("number of runs")
    never = int(np.sum(~np.isfinite(times)))
    ax.set_title(_title(result) + (f"; {never} never within 5 mm" if never else ""), fontsize=9)
    fig.tight_layout()
    return fig


def _plot_starts(result: dict):
    import matplotlib.pyplot as plt
    import numpy as np

    from seds_drake.data.synthetic import TARGET
    from seds_drake.reporting.obstacle_plots import OUTCOME_COLOURS

    runs = result["runs"]
    target = np.asarray(result.get("target_m", TARGET), dtype=float)
    starts = np.array([r["start_offset_m"] for r in runs], dtype=float) + target
    status = np.array([r["status"] for r in runs])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for ax, (i, j), (a, b) in zip(axes, ((0, 1), (0, 2)), (("x", "y"), ("x", "z")), strict=True):
        for name, colour in OUTCOME_COLOURS.items():
            chosen = status == name
            if not chosen.any():
                continue
            big = name != "converged"
            ax.scatter(starts[chosen, i], starts[chosen, j], s=28 if big else 8, c=colour,
                       label=f"{name} ({int(chosen.sum())})", zorder=3 if big else 2,
                       edgecolors="k" if big else "none", linewidths=0.5)
        ax.scatter(*target[[i, j]], marker="*", s=200, c="gold", edgecolors="k",
                   zorder=4, label="target")
        ax.set_xlabel(f"{a} [m] (robot frame)")
        ax.set_ylabel(f"{b} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_title("start positions, top view", fontsize=9)
    axes[1].set_title("start positions, side view", fontsize=9)
    axes[1].legend(fontsize=8, loc="best")
    fig.suptitle(_title(result), fontsize=10)
    fig.tight_layout()
    return fig
