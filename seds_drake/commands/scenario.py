"""``seds-drake scenario NAME...``: run closed-loop experiments of thesis 5.3 and report them.

Besides the packaged scenarios (``--list``), one of your own:
``--scenario-file S.yaml --scenario-name NAME``, ``--scenario-text YAML`` and
``--target X Y Z`` (robot frame, m), layered in that order over the packaged
defaults (:mod:`seds_drake.diagrams.scenario_files`).  A scenario of your own
that sets no ``target`` reaches the attractor the model file records (when it
records one).  ``--scenario-text`` and ``--target`` also apply to every named
packaged scenario.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types
    from seds_drake.commands._parallel_options import add_parallel_options, add_runs_option
    from seds_drake.commands._scenario_options import add_scenario_options, finite

    parser = sub.add_parser(
        "scenario",
        help="run a closed-loop scenario (thesis 5.3) with a trained SEDS model",
        description="Run closed-loop scenarios on the simulated elastic arm and write "
        "plots and metrics. The packaged scenarios are listed with --list; run one of your "
        "own with --scenario-file/--scenario-name, --scenario-text or --target.",
    )
    parser.add_argument("names", nargs="*",
                        help="packaged scenario names (several are compared; default: none)")
    parser.add_argument("--list", action="store_true",
                        help="list the packaged scenarios and exit (default: off)")
    parser.add_argument("--model", type=Path, default=None,
                        help="SEDS model file (.npz, in metres) to drive the arm (required "
                        "to run; default: none)")
    parser.add_argument(
        "--quatds",
        type=Path,
        default=None,
        help="QuatDS model file for orientation scenarios (default: fit one on the built-in set)",
    )
    parser.add_argument("--target", type=finite, nargs=3, metavar=("X", "Y", "Z"), default=None,
                        help="reach this target: robot frame, m (default: the scenario's "
                        "target; a scenario of your own: the model's attractor, else the "
                        "synthetic set's 0.4 -0.3 0.1)")
    parser.add_argument("--max-acceleration", type=_types.positive, default=None,
                        help="bound of the motion generator's frozen acceleration, m/s^2, "
                        "beside config.max_speed (docs/design/speed-limit.md; default: the "
                        "scenario's config.max_acceleration)")
    parser.add_argument("--max-jerk", type=_types.positive, default=None,
                        help="bound of its frozen jerk, m/s^3 (default: the scenario's "
                        "config.max_jerk)")
    parser.add_argument("--temperature", type=_temperature, default=None,
                        help="gating temperature beta in (0, 1] the model is evaluated with "
                        "(docs/design/motor-limits.md), or 'model' (the model file's own; "
                        "default: the scenario's config.temperature, else the model's own)")
    parser.add_argument("--out", type=Path, default=Path("report/scenarios"),
                        help="output folder (default: report/scenarios)")
    parser.add_argument(
        "--replay",
        action="store_true",
        help="also write a Meshcat HTML replay (runs every scenario in this process, "
        "without --runs; default: off)",
    )
    add_scenario_options(parser, "scenario runs every field")
    add_runs_option(parser, "OUT/runs.jsonl, with the logged signals in OUT/runs_signals/")
    add_parallel_options(parser)
    parser.set_defaults(func=run)


def _scenarios(args: argparse.Namespace) -> tuple[list, list[bool]]:
    """The scenarios to run, and for each whether it is one of your own that sets no target."""
    from seds_drake.commands._scenario_options import scenario_of
    from seds_drake.diagrams.scenario_files import load_scenario

    named = list(dict.fromkeys(args.names))
    if args.scenario_name is not None and args.scenario_file is None:
        named.append(args.scenario_name)  # a packaged scenario, named by the option
    scenarios = [load_scenario(scenario_name=name, scenario_text=args.scenario_text)
                 for name in named]
    own = [False] * len(scenarios)
    if args.scenario_file is not None or not scenarios:
        scenario, fields = scenario_of(args)
        if args.scenario_file is None:
            scenario.name = "target" if args.target is not None else "custom"
        scenarios.append(scenario)
        own.append("target" not in fields)
    names = [s.name for s in scenarios]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"scenario names must differ, {twice} given twice")
    return scenarios, own


def run(args: argparse.Namespace) -> int:
    from seds_drake.commands._scenario_options import given
    from seds_drake.diagrams.scenarios import SCENARIOS

    if args.list or not (args.names or given(args) or args.target is not None):
        for name, s in SCENARIOS.items():
            print(f"{name:<22}{s.description}")
        return 0
    # Before any work: a typo'd key or a bad value ends the command here.
    scenarios, own = _scenarios(args)
    if args.model is None:
        raise ValueError(
            "--model is required (train one with 'seds-drake train' or 'seds-drake demo')"
        )
    if args.replay and (args.n_jobs != 1 or args.scheduler is not None):
        raise ValueError("--replay runs the scenarios in this process; drop --n-jobs/--scheduler")
    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.core.provenance import provenance
    from seds_drake.diagrams.report import (
        comparison_table,
        plot_joint_errors,
        plot_tcp_comparison,
        write_metrics,
    )
    from seds_drake.ds.seds import SEDS
    from seds_drake.studies.run_log import check_run_log

    runs = Path(args.runs) if args.runs else args.out / "runs.jsonl"
    check_run_log(None if args.replay else runs, "--runs")
    check_writable(args.out, folder=True)
    check_writable(None if args.replay else runs)
    model = SEDS.load(args.model)
    attractor = getattr(model, "data_attractor_", None)
    for scenario, reaches_the_model in zip(scenarios, own, strict=True):
        if reaches_the_model and attractor is not None and len(attractor) == 3:
            scenario.target = [float(v) for v in attractor]
        if args.target is not None:
            scenario.target = [float(v) for v in args.target]
        bounds = {name: getattr(args, name) for name in ("max_acceleration", "max_jerk")
                  if getattr(args, name) is not None}
        if args.temperature is not None:
            bounds["temperature"] = None if args.temperature == "model" else args.temperature
        if bounds:
            scenario.config = scenario.config.replace(**bounds)
        scenario.validate()
    quatds = None
    if any(s.config.orientation for s in scenarios):
        from seds_drake.ds.quatds import QuatDS

        if args.quatds is not None:
            quatds = QuatDS.load(args.quatds)
        else:
            from seds_drake.data import synthetic_reaching

            print("fitting a QuatDS (K = 3) on the built-in demonstrations' orientations")
            quatds = QuatDS(n_components=3).fit(synthetic_reaching())
    with Outputs() as outputs:
        if args.replay:
            results = _run_with_replay(scenarios, model, quatds, args.out, outputs)
        else:
            from seds_drake.diagrams.studies import run_scenarios

            results = run_scenarios(scenarios, model, quatds, n_jobs=args.n_jobs,
                                    scheduler=args.scheduler, out=runs, progress=True)
            print(f"runs in {runs}")
        stem = "_".join(results)
        metrics = {**provenance(args.argv), **{n: r.metrics for n, r in results.items()}}
        for path in (
            outputs.save(args.out / f"tcp_{stem}.png", lambda p: plot_tcp_comparison(results, p)),
            outputs.save(args.out / f"joint_errors_{stem}.png",
                         lambda p: plot_joint_errors(results, p)),
            outputs.save(args.out / f"metrics_{stem}.json", lambda p: write_metrics(p, metrics)),
        ):
            print(f"wrote {path}")
        print(comparison_table(results))
    return 0


def _run_with_replay(scenarios, model, quatds, out: Path, outputs) -> dict:
    """Each scenario in this process, recorded in Meshcat; writes one HTML replay each."""
    from pydrake.geometry import StartMeshcat
    from tqdm import tqdm

    from seds_drake.core.files import write_text
    from seds_drake.diagrams.replay import replay_html
    from seds_drake.diagrams.scenarios import run_scenario

    meshcat = StartMeshcat()
    results = {}
    for s in scenarios:
        with tqdm(total=s.duration, desc=s.name, unit="sim s") as bar:
            results[s.name] = run_scenario(
                s,
                model,
                quatds,
                meshcat=meshcat,
                progress=lambda t, _d, bar=bar: bar.update(t - bar.n),
            )
        html = replay_html(meshcat, f"Replay of {s.name}")
        path = outputs.save(out / f"replay_{s.name}.html", lambda p, html=html: write_text(p, html))
        print(f"wrote {path}")
        meshcat.Delete()
    return results


def _temperature(text: str):
    """``--temperature``: 'model' or a number in (0, 1] (checked as ``train --temperature``)."""
    from seds_drake.commands.train import _temperature as number

    return text if text == "model" else number(text)
