"""``legswing sim``: linearize, reproduce, sweep, rig.

Parsing and printing only; every subcommand calls an importable function of
the same name in sim/ (linearize_report, reproduce, run_sweep, run_rig); the
rig's trials run on the SIH stack (legswing.host.twin.rig_sim).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from legswing.host.errors import UserError
from legswing.host.run.outputs import output_dir, output_file
from legswing.host.run.units import write_units
from legswing.sim.reference.params import Formulation, Params, ParamStatus, validate

_FORMULATIONS = {"delta": Formulation.DELTA, "affine": Formulation.AFFINE}
DEFAULT_DRAWS = 100  # plants drawn from a fit's uncertainty


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    sim = subparsers.add_parser(
        "sim", help="simulate the paper's pendulum and the bench rig",
        description="Simulations of the paper (Sec. 4) driven by the reference controller.",
    )
    sub = sim.add_subparsers(dest="sim_command", metavar="SIMCOMMAND", required=True)

    lin = sub.add_parser("linearize", help="U0, a, b of each model and their bounds over the box")
    lin.add_argument("--json", action="store_true", help="print JSON instead of a table")
    lin.add_argument("--box-grid", type=int, default=3, help="grid points per box axis (default 3)")
    lin.add_argument("--engine", choices=("native", "scipy"), default="native",
                     help="the C++ plant (default) or the SciPy reference (solve_ivp, Brent)")
    _common(lin, periods=False)
    lin.set_defaults(func=_linearize)

    rep = sub.add_parser("reproduce", help="Fig. 4(a-d), 5(a-b) and summary.json")
    rep.add_argument("--out", type=Path, required=True, help="output folder")
    rep.add_argument("--start-error", type=float, default=0.3, help="z(0) = (1 + E) z0 (default 0.3)")
    # --mass/--damping as in `legswing twin`; --m/--c kept for the scripts that use them
    rep.add_argument("--mass", "--m", dest="m", type=float, default=1.889,
                     help="plant mass (kg), paper: 1.889")
    rep.add_argument("--damping", "--c", dest="c", type=float, default=0.0889,
                     help="viscous damping c (N*m*s/rad), paper: 0.0889")
    _common(rep, periods=20)
    rep.set_defaults(func=_reproduce)

    sw = sub.add_parser("sweep", help="settling period over 1 <= m <= 3, 0 <= c <= 0.2",
                        description="Plants x starts x noise seeds x laws, on the native engine "
                                    "(the core's on_event against a C++ pendulum) or the SciPy "
                                    "reference; a grid over the box or a Monte Carlo draw from it.")
    sw.add_argument("--out", type=Path, required=True, help="output folder (table, figures)")
    sw.add_argument("--grid", type=int, default=11, help="grid points per axis (default 11)")
    sw.add_argument("--monte-carlo", type=int, metavar="N",
                    help="N plants drawn uniformly from the box instead of the grid")
    sw.add_argument("--mc-seed", type=int, default=1, help="seed of the Monte Carlo draw (default 1)")
    sw.add_argument("--plant", type=Path, metavar="PLANT.json",
                    help="draw the plants from this fit's uncertainty instead of the paper's box "
                         f"(--monte-carlo of them, default {DEFAULT_DRAWS}; seed --mc-seed)")
    sw.add_argument("--engine", choices=("native", "scipy", "sih"), default=None,
                    help="native C++ engine (default), the SciPy reference loop, or sih: every run "
                         "a trial on the twin's SIH stack (the default for --plant fits with Coulomb "
                         "friction, an angle offset or a torque delay); --bounds box/box-c are "
                         "computed on the same event-level engine")
    sw.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on a Dask scheduler (tcp://HOST:PORT), or 'local' for a loopback "
                         "LocalCluster of --workers processes (needs legswing[dask])")
    sw.add_argument("--block", type=int, help="plants per task (default 200 native, 1 scipy)")
    sw.add_argument("--start-error", default="0.3",
                    help="z(0) = (1 + E) z0; a comma-separated list is an axis (default 0.3)")
    sw.add_argument("--seeds", type=int, default=1, help="noise seeds 0..N-1 (default 1)")
    sw.add_argument("--noise", type=float, default=0.0,
                    help="sd of the omega noise the controller sees at each event (rad/s, default 0)")
    sw.add_argument("--laws", help="comma-separated laws (default: the six variant x mode)")
    sw.add_argument("--law", help="comma-separated law families, each for every variant: "
                    "gradient (the paper's), gradient-kf, rls, rls-kf (replaces --laws)")
    sw.add_argument("--bounds", choices=("params", "box", "box-c"), default="params",
                    help="bounds: from the parameters (paper's), the box's measured a, b range, "
                    "or a, b and the offset c from the box")
    sw.add_argument("--format", choices=("csv", "parquet"), default="csv",
                    help="table file format (parquet needs legswing[parquet])")
    sw.add_argument("--per-period", action="store_true", help="also write every period's error")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    _common(sw, periods=30)
    sw.set_defaults(func=_sweep)

    rig = sub.add_parser("rig", help="the bench rig of Sec. 4.2-4.3: Fig. 7-8, five seeds")
    rig.add_argument("--out", type=Path, required=True, help="output folder")
    rig.add_argument("--duration", type=float, default=30.0, help="trial length (s, default 30)")
    rig.add_argument("--seeds", type=int, default=5, help="trials per mass (default 5)")
    rig.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    rig.add_argument("--springs", action="store_true", help="model the two 1.13 N/m springs")
    rig.add_argument("--plant", type=Path, metavar="PLANT.json",
                     help="a fitted plant (legswing fit) instead of the bar and its added masses")
    rig.add_argument("--params", type=Path, help="JSON object overriding the defaults")
    rig.add_argument("--formulation", choices=tuple(_FORMULATIONS), help="override the formulation")
    rig.set_defaults(func=_rig)

    laws = sub.add_parser("laws", help="compare the control laws: box grid with and without noise, the rig",
                          description="Every law family and variant over the 11 x 11 box (native engine), "
                          "noise-free from +-30 %% and with omega noise over five seeds; then the rig "
                          "at tick level. Writes laws.md (the tables) and the heat maps.")
    laws.add_argument("--out", type=Path, required=True,
                      help="folder in which a new laws-YYYYmmdd-HHMMSS-N folder is created")
    laws.add_argument("--grid", type=int, default=11, help="grid points per axis (default 11)")
    laws.add_argument("--periods", type=int, default=30, help="swing periods (default 30)")
    laws.add_argument("--no-rig", action="store_true", help="skip the tick-level rig comparison")
    laws.add_argument("--plant", type=Path, metavar="PLANT.json",
                      help="a fitted plant: the box becomes --draws plants from its uncertainty, "
                           "the rig this plant")
    laws.add_argument("--draws", type=int, default=DEFAULT_DRAWS,
                      help=f"plants drawn from --plant (default {DEFAULT_DRAWS})")
    laws.add_argument("--draw-seed", type=int, default=1, help="seed of the draws (default 1)")
    laws.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    laws.set_defaults(func=_laws)


def _common(p: argparse.ArgumentParser, periods: int | bool) -> None:
    p.add_argument("--params", type=Path, help="JSON object overriding the default parameters")
    p.add_argument("--formulation", choices=tuple(_FORMULATIONS), help="override the formulation")
    p.add_argument("--t-s", dest="t_s", type=float, help="override the pulse duration t_s (s)")
    p.add_argument("--energy-mass", choices=("model", "plant"), default="model",
                   help="mass in E: m_hat (firmware, default) or the plant's m (paper Sec. 3.4.2)")
    if periods:
        # --swings as in `legswing twin` (one swing = one period); --periods kept
        p.add_argument("--swings", "--periods", dest="periods", type=int, default=int(periods),
                       help=f"full swings (periods) to simulate (default {periods})")


def _params(args: argparse.Namespace) -> Params:
    from legswing.host.params_file import ParamsFileError, load_params

    try:
        p = load_params(args.params)
    except ParamsFileError as exc:
        raise UserError(str(exc)) from None
    if getattr(args, "formulation", None):
        p = dataclasses.replace(p, formulation=_FORMULATIONS[args.formulation])
    if getattr(args, "t_s", None) is not None:
        p = dataclasses.replace(p, t_s=args.t_s)
    status = validate(p)
    if status != ParamStatus.OK:
        raise UserError(f"parameter set rejected: {ParamStatus(status).name}")
    return p


def _positive(value: float, name: str) -> None:
    if not (value > 0) or not math.isfinite(value):
        raise UserError(f"{name} must be a positive number, got {value}")


def _linearize(args: argparse.Namespace) -> int:
    from legswing.sim.linearize import linearize_report

    if args.box_grid < 2:
        raise UserError("--box-grid must be at least 2")
    report = linearize_report(_params(args), args.energy_mass, args.box_grid, args.engine)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(format_linearize(report))
    return 0


def format_linearize(r: dict[str, Any]) -> str:
    """The linearisation beside the paper's Sec. 4.1 constants."""
    paper = r["paper"]
    lines = [
        f"E0 = {r['E0']:.6g} J (paper {paper['E0']})   U0 = {r['U0']:.3g} N m (paper 0)   "
        f"t_s = {r['t_s']:g} s   E uses the {r['energy_mass']} mass",
        f"{'':22}{'measured':>24}{'paper':>20}",
    ]
    for name in ("1Mo", "2Mo"):
        m, pm = r["models"][name], paper[name]
        lines += [
            f"{name} a{'':17}{m['a']:>24.6f}{pm['a']:>20}",
            f"{name} b{'':17}{m['b']:>24.6f}{pm['b']:>20}",
            f"{name} a bounds{'':10}{_pair(m['a_bounds']):>24}{_pair(pm['a_bounds']):>20}",
            f"{name} b bounds{'':10}{_pair(m['b_bounds']):>24}{_pair(pm['b_bounds']):>20}",
        ]
    m = r["models"]["2Mo"]
    lines.append(f"2Mo b3 (second half)    {m['b3']:>24.6f}{-paper['2Mo']['b']:>20}")
    t = r["true_plant"]
    lines.append(
        f"true plant m={t['m']}, c={t['c']}: 1Mo a={t['1Mo']['a']:.4f} b={t['1Mo']['b']:.4f} "
        f"U0={t['1Mo']['U0']:.4f}; 2Mo a={t['2Mo']['a']:.4f} b={t['2Mo']['b']:.4f} U0={t['2Mo']['U0']:.4f}"
    )
    lines.append(f"t_s at which the nominal b equals the paper's 0.1546: {r['t_s_for_paper_b']:.5f} s")
    return "\n".join(lines)


def _pair(v: list[float]) -> str:
    return f"[{v[0]:.4f}, {v[1]:.4f}]"


def _reproduce(args: argparse.Namespace) -> int:
    from legswing.sim.reproduce import ReproduceConfig, reproduce

    _positive(args.m, "--mass")
    if not (args.c >= 0):
        raise UserError(f"--damping must be >= 0, got {args.c}")
    if args.periods < 1:
        raise UserError("--swings must be at least 1")
    config = ReproduceConfig(
        _params(args), m=args.m, c=args.c, periods=args.periods,
        start_error=args.start_error, energy_mass=args.energy_mass,
    )
    out = output_dir(args.out, "reproduce")
    result = reproduce(out, config)
    print(f"{'variant':14} {'mode':9} {'settle_2':>8} {'settle_10':>9} {'final %':>9}")
    for variant, modes in result.items():
        for mode, entry in modes.items():
            print(
                f"{variant:14} {mode:9} {_cell(entry['settle_2']):>8} {_cell(entry['settle_10']):>9} "
                f"{entry['error_pct'][-1]:>9.3f}"
            )
    print(f"wrote {out}/summary.json and figures fig4a-d, fig5a-c")
    return 0


def _cell(v: int | None) -> str:
    return "-" if v is None else str(v)


def _sweep(args: argparse.Namespace) -> int:
    from legswing.sim.linearize import box_bounds, with_bounds
    from legswing.sim.sweep_grid import (
        SweepSpec,
        box_draws,
        box_grid,
        family_laws,
        law_by_name,
        paper_laws,
    )
    from legswing.sim.sweep_output import (
        ParquetMissing,
        format_grid_table,
        format_summary,
        grid_heatmap,
        monte_carlo_figure,
        table_columns,
        write_table,
    )
    from legswing.sim.sweep_run import DaskMissing, run_sweep_spec

    if args.grid < 1 or args.periods < 1:
        raise UserError("--grid and --swings must be at least 1")
    for name in ("workers", "block", "monte_carlo"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise UserError(f"--{name.replace('_', '-')} must be at least 1")
    if args.seeds < 1:
        raise UserError("--seeds must be at least 1")
    if not (args.noise >= 0.0) or not math.isfinite(args.noise):
        raise UserError(f"--noise must be a finite number >= 0, got {args.noise}")
    try:
        starts = tuple(float(v) for v in args.start_error.split(","))
    except ValueError:
        raise UserError(f"--start-error must be numbers separated by commas, got {args.start_error!r}") from None
    try:
        if args.law:
            laws = tuple(lw for f in args.law.split(",") for lw in family_laws(f.strip()))
        elif args.laws:
            laws = tuple(law_by_name(n.strip()) for n in args.laws.split(","))
        else:
            laws = paper_laws()
    except ValueError as exc:
        raise UserError(str(exc)) from None
    params = _params(args)
    if args.plant is not None and args.bounds != "params":
        raise UserError(f"--bounds {args.bounds} measures the paper's box, not the fitted plant's "
                        "draws: use --bounds params with --plant")
    if args.bounds in ("box", "box-c"):
        if args.engine == "sih":
            raise UserError(f"--bounds {args.bounds} measures the box at event level: "
                            "use --engine native or scipy with it")
        box = box_bounds(params, energy_mass=args.energy_mass, engine=args.engine or "native")
        params = with_bounds(params, box, offsets=args.bounds == "box-c")
    if args.plant is not None:
        plants = _fitted_draws(args.plant, args.monte_carlo or DEFAULT_DRAWS, args.mc_seed)
    else:
        plants = box_draws(args.monte_carlo, args.mc_seed) if args.monte_carlo else box_grid(args.grid)
    engine = sweep_engine(plants, args.engine, args.plant)
    spec = SweepSpec(params, plants, laws=laws, start_errors=starts, seeds=tuple(range(args.seeds)),
                     noise_sd=args.noise, periods=args.periods, energy_mass=args.energy_mass)
    if args.format == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise UserError("--format parquet needs pyarrow: pip install 'legswing[parquet]'") from None
    out = output_dir(args.out, "sweep")  # before the computing: a bad --out fails now
    try:
        table = run_sweep_spec(spec, engine, workers=args.workers, scheduler=args.scheduler,
                               progress=not args.no_progress, block_plants=args.block,
                               block_runner=_sih_block_runner() if engine == "sih" else None)
        path = write_table(table, out / f"sweep.{args.format}", args.format, args.per_period)
        write_units(out, {path.name: list(table_columns(table, args.per_period))})
    except (DaskMissing, ParquetMissing) as exc:
        raise UserError(str(exc)) from None
    if plants.grid_shape is not None:
        print(format_grid_table(table))
        figure = grid_heatmap(table, out / "sweep_settle_2.png")
        cols = table_columns(table)
        rows = [{k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in cols.items()}
                for i in range(len(cols["m"]))]
        (out / "sweep.json").write_text(
            json.dumps({"periods": args.periods, "engine": engine, "points": rows}, indent=1) + "\n")
    else:
        print(format_summary(table))
        figure = monte_carlo_figure(table, out / "monte_carlo_settle_2.png")
    print(f"wrote {path} and {figure}")
    return 0


def sweep_engine(plants: Any, asked: str | None, plant_path: Path | None) -> str:
    """The engine a sweep runs on: ``asked``, else native unless a plant needs the SIH stack.

    UserError if an event-level engine is asked for plants it cannot simulate.
    """
    missing = plants.missing_terms()
    if asked in ("native", "scipy") and missing:
        raise UserError(f"--plant {plant_path}: the event-level sweep engines simulate I, G, c and k "
                        f"only, and this plant has {', '.join(missing)}: use --engine sih")
    return asked or ("sih" if missing else "native")


def _sih_block_runner() -> Any:
    from legswing.host.twin.sweep_sih import run_block_sih

    return run_block_sih


def _laws(args: argparse.Namespace) -> int:
    from legswing.sim.law_compare import compare, compare_rig, format_rig_rows

    if args.grid < 2 or args.periods < 11:
        raise UserError("--grid must be at least 2 and --periods at least 11")
    if args.workers is not None and args.workers < 1:
        raise UserError("--workers must be at least 1")
    if args.draws < 1:
        raise UserError("--draws must be at least 1")
    plants = None
    fitted: dict[str, Any] = {}
    if args.plant is not None:
        plants = _fitted_draws(args.plant, args.draws, args.draw_seed)
        fitted = _fitted_rig_plant(args.plant)
    out = output_dir(args.out, "laws")  # a new folder: an earlier laws.md is never overwritten
    engine = "native" if plants is None else sweep_engine(plants, None, args.plant)
    table, figures = compare(out, args.grid, args.periods, workers=args.workers, plants=plants,
                             engine=engine,
                             block_runner=_sih_block_runner() if engine == "sih" else None)
    box = "the box" if plants is None else f"{len(plants)} plants drawn from {args.plant}"
    level = "Event level" if engine != "sih" else "Tick level (SIH stack, engine sih)"
    text = ["# Control laws compared (legswing sim laws)", "", f"## {level}, {box}", "", table, ""]
    if not args.no_rig:
        from legswing.host.twin.rig_sim import RigSimError, run_sih_trial
        from legswing.sim.rig import RigSetup

        try:
            rig_rows = compare_rig(run_sih_trial, workers=args.workers, base=RigSetup(**fitted))
        except RigSimError as exc:
            raise UserError(f"--plant {args.plant}: {exc}") from None
        where = "the bench rig" if not fitted else f"the plant of {args.plant}"
        text += [f"## Tick level (SIH), {where}", "", format_rig_rows(rig_rows), ""]
    report = output_file(out / "laws.md")
    report.write_text("\n".join(text))
    print("\n".join(text))
    print(f"wrote {', '.join(str(f) for f in [report, *figures])}")
    return 0


def _fitted_rig_plant(path: Path) -> dict[str, Any]:
    """RigSetup's fields for a plant.json, read and checked as `twin --plant` does."""
    from legswing.host.twin.rig_sim import RigSimError, fitted_plant

    if not path.is_file():  # not the twin's named plants either: a file or nothing
        raise UserError(f"--plant {path}: no such file (`legswing fit` writes a plant.json)")
    try:
        plant, initial, eps = fitted_plant(str(path))
    except RigSimError as exc:
        raise UserError(str(exc)) from None
    return {"plant": plant, "plant_label": f"plant {path.name}", "initial": initial,
            "coulomb_smoothing": eps}


def _fitted_draws(path: Path, n: int, seed: int) -> Any:
    """Plants (sweep_grid.Plants) drawn from the fit at ``path``; UserError if impossible."""
    from legswing.sim.plant_model import PlantFileError, read_plant_json
    from legswing.sim.sweep_grid import fitted_draws

    try:
        return fitted_draws(read_plant_json(path), n, seed)
    except PlantFileError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc.strerror}") from None
    except ValueError as exc:
        raise UserError(f"--plant {path}: {exc}") from None


def _rig(args: argparse.Namespace) -> int:
    from legswing.host.twin.rig_sim import RigSimError, run_sih_trial
    from legswing.sim.plant import RigConfig
    from legswing.sim.rig import RIG_MASSES, RigSetup, plot_rig, run_rig, summarize

    _positive(args.duration, "--duration")
    if args.seeds < 2:
        raise UserError("--seeds must be at least 2 (a standard deviation needs two trials)")
    if args.workers is not None and args.workers < 1:
        raise UserError("--workers must be at least 1")
    if args.plant is not None and args.springs:
        raise UserError("--springs and --plant: a fitted plant has its own stiffness")
    setup = RigSetup(rig=RigConfig(springs=args.springs), base=_params(args), duration_s=args.duration)
    if args.plant is not None:
        setup = dataclasses.replace(setup, **_fitted_rig_plant(args.plant))
    out = output_dir(args.out, "rig")  # before the computing: a bad --out fails now
    try:
        trials = run_rig(setup, run_sih_trial, RIG_MASSES, tuple(range(args.seeds)), workers=args.workers)
    except RigSimError as exc:
        raise UserError(f"sim rig: {exc}") from None
    summary = summarize(trials)
    paths = plot_rig(trials, out)
    (out / "rig_summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    width = max(22, *(len(key) for key in summary))
    print(f"{'case':{width}} {'mean |error| last 10 swings':>28} {'torque sd':>10}  a/b at the end")
    for key, entry in summary.items():
        gains = " ".join(f"{g:.2f}" for g in entry["gain_final"])
        print(f"{key:{width}} {entry['tail_abs_error_pct']:>27.2f}% {entry['tail_torque_sd']:>10.3f}  {gains}")
    print("wrote " + ", ".join(str(p) for p in paths) + f", {out / 'rig_summary.json'}")
    return 0
