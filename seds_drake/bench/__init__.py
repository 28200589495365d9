"""Benchmarks, run as ``seds-drake bench TOPIC``.

Each topic is a module here with ``add_arguments(parser)`` and
``run(args) -> dict``; the command prints the numbers and can write them as
JSON.  Benchmarks pin BLAS to one thread (``OMP_NUM_THREADS=1``) because
numpy's threads fight over this machine's two cores and make timings
unstable; each report says so.
"""

TOPICS: dict[str, str] = {
    # topic name -> module path; modules are imported only when run
    "dynamics": "seds_drake.bench.dynamics",
    "esp": "seds_drake.bench.esp",
    "mapping": "seds_drake.bench.mapping",
    "quatds": "seds_drake.bench.quatds",
    "reaching": "seds_drake.bench.reaching",
    "seds": "seds_drake.bench.seds",
    "training": "seds_drake.bench.training",
}
