"""``robustness optimize`` and ``robustness variance``: design optimisation from the command line.

    robustness optimize EXPERIMENT [MORE_EXPERIMENTS ...] [--method cmaes|grid] [--budget N] [--resolution N|N,M,..]
        [--sigma0 S] [--popsize N] [--samples N] [--iterations N] [--seed S] [--generations N]
        [--max-time S] [--log-mode M] [--workers N] [--out DIR | --resume DIR] [--landscape RESULT.json]
        [--validate-top K] [--validate-seeds N] [--validate-samples N] [--validate-iterations N]
        [--param name=start] [--set key=value] [--json] [--quiet]
    robustness variance EXPERIMENT --samples 4,8,16,32 --repeats N [--iterations N] [--seed S]
        [--param name=value] [--workers N] [--plot out.png] [--json]

Thin over :mod:`robustness_ros.core.optimize` (:class:`~robustness_ros.core.optimize.run.Optimization`,
:func:`~robustness_ros.core.optimize.variance.radius_spread`); the progress bar goes to
stderr. Registered on the ``robustness`` parser by :func:`add_optimize_commands`; bad input
exits 2 with one line naming the field.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..core.evaluation import make_pool
from ..core.minrad.wording import brief
from ..core.model.experiment import load_experiment
from ..core.model.validation_settings import VALIDATION_SETTINGS
from ..core.optimize.result import OptimizationResult
from ..core.optimize.run import Optimization
from ..core.optimize.search import default_popsize
from ..core.optimize.settings import resolve_optimize
from ..core.optimize.validation import Validation
from ..core.optimize.variance import radius_spread
from .common import (
    UsageError,
    add_command,
    experiment_args,
    key_values,
    load_experiment_arg,
    parameter_values,
    progress,
)
from .sigterm import exit_if_terminating, terminating


def _ints(text: str, flag: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected an integer or a comma-separated list of integers") from None
    if not values:
        raise UsageError(f"{flag} {text!r}: expected at least one integer")
    return values


def _resolution(text: str | None):
    """``N`` (every parameter) or ``N,M,...`` (one per parameter)."""
    if text is None:
        return None
    values = _ints(text, "--resolution")
    return values[0] if len(values) == 1 else values


def _experiment(args, starts_as_defaults: bool):
    """The experiment with --set overrides; --param values become parameter defaults (the
    CMA-ES start) for optimize, the evaluated design for variance."""
    params = parameter_values(args)
    if starts_as_defaults:
        defaults = {f"parameters.{name}.default": value for name, value in params.items()}
        return load_experiment_arg(args, defaults), {}
    return load_experiment_arg(args), params


def _fmt_params(values: dict) -> str:
    return ", ".join(f"{k} = {v:.5g}" for k, v in values.items())


def cmd_optimize(args) -> int:
    """Maximise R* over the experiment's design parameters (grid or CMA-ES)."""
    limits = {"budget": args.budget, "max_generations": args.generations, "max_time": args.max_time}
    limits.update({name: getattr(args, name) for name in VALIDATION_SETTINGS})
    limits = {k: v for k, v in limits.items() if v is not None}
    if args.resume:
        given = [flag for flag, value in (("--method", args.method), ("--resolution", args.resolution),
                                          ("--sigma0", args.sigma0), ("--popsize", args.popsize),
                                          ("--samples", args.samples), ("--iterations", args.iterations),
                                          ("--seed", args.seed), ("--out", args.out), ("--log-mode", args.log_mode),
                                          ("--set", args.set), ("--param", args.param),
                                          ("MORE_EXPERIMENTS", args.also or None)) if value is not None]
        if given:
            raise UsageError(f"{given[0]}: cannot be changed when resuming (the run keeps its settings); "
                             "only --budget, --generations, --max-time and --validate-* may be given")
        opt = Optimization.resume(args.resume, command=" ".join(sys.argv), **limits)
    else:
        experiment, _ = _experiment(args, starts_as_defaults=True)
        also = [load_experiment(name, key_values(args.set, "--set")) for name in args.also]
        settings = resolve_optimize(
            experiment, method=args.method, resolution=_resolution(args.resolution), sigma0=args.sigma0, popsize=args.popsize, samples=args.samples,
            iterations=args.iterations, seed=args.seed, log_mode=args.log_mode, tie_break=args.tie_break,
            also=also, **limits)
        opt = Optimization.create(settings, args.out, command=" ".join(sys.argv))
    landscape = None
    if args.landscape:
        try:
            landscape = json.loads(Path(args.landscape).read_text())["landscape"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UsageError(f"--landscape {args.landscape}: not a grid result.json ({exc})") from None
    s = opt.settings
    with make_pool(args.workers or s.experiment.minrad.workers) as pool, \
            progress(planned_evaluations(opt), f"optimize {s.experiment.name} ({s.method})", args.quiet,
                     "eval") as bar:
        bar.update(opt.state.evaluations)
        sims = [opt.state.simulations]

        def on_trial(_rec):
            sims[0] += 1
            if sims[0] % 25 == 0:
                bar.set_postfix_str(_postfix(opt.state.history[-1] if opt.state.history else None, sims[0]),
                                    refresh=True)

        def on_generation(rec):
            bar.update(rec.evaluations - bar.n)
            bar.set_postfix_str(_postfix(rec, sims[0]), refresh=True)

        result = opt.run(opt.pool_evaluator(pool, on_trial=on_trial), on_generation=on_generation,
                         landscape=landscape, should_stop=terminating)
    exit_if_terminating()  # stopped by SIGTERM: checkpoint and logs written, no partial result printed
    if args.json:
        print(json.dumps(result.to_dict(), indent=1))
    else:
        print(optimize_summary(result))
    return 0


def planned_evaluations(opt) -> int:
    """The evaluations the run will make if no other limit stops it first: the budget, or
    fewer when a generation limit comes first (the progress estimate's total)."""
    s = opt.settings
    total = s.budget
    if s.max_generations is not None:  # counted over the whole run, resumed or not
        popsize = s.popsize or default_popsize(s.experiment.parameters.dim)
        left = max(0, s.max_generations - opt.state.generations)
        total = min(total, opt.state.evaluations + left * popsize)
    return total


def _postfix(rec, sims: int) -> str:
    if rec is None:
        return f"sims {sims}"
    return f"gen {rec.generation} best R* {rec.best_radius:.4g} sigma {rec.sigma:.3g} sims {sims}"


def optimize_summary(result: OptimizationResult) -> str:
    """A human-readable account of an optimisation result."""
    lines = [f"experiment      {result.experiment} ({result.method}, seed {result.settings.seed})"]
    if result.settings.also:
        lines[0] += f", score = min R* over {', '.join(e.name for e in result.settings.experiments)}"
    if result.best is not None:
        b = result.best
        lines.append(f"best            {_fmt_params(b.parameters)}: {brief(b.radius, b.radius_upper)} "
                     f"(candidate {b.index}, generation {b.generation})")
        lines += [f"  {name:<13} {brief(lo, hi)}" for name, (lo, hi) in b.parts.items()]
    if result.mean is not None:
        lines.append(f"CMA-ES mean     {_fmt_params(result.mean.parameters)} (sigma {result.mean.sigma:.3g})")
    lines.append(f"evaluations     {result.evaluations} in {result.generations} generations, "
                 f"{result.simulations} simulations, {result.elapsed:.1f} s")
    lines.append("history         " + " ".join(f"{h.best_radius:.4g}" for h in result.history))
    lines.append(f"stopped         {', '.join(result.stop_reasons) or '-'}")
    if result.validation is not None:
        lines += validation_summary(result.validation)
    invalid = [c for c in result.candidates if c.invalid]
    if invalid:
        lines.append(f"invalid         {len(invalid)} candidate(s) settled on another attractor and scored 0: "
                     + ", ".join(f"{c.index} ({_fmt_params(c.parameters)})" for c in invalid[:5])
                     + (" ..." if len(invalid) > 5 else ""))
    lines += [f"warning         {w}" for w in result.warnings]
    lines.append(f"report          {result.report_path}")
    lines += [f"plot            {p}" for p in result.plots.values()]
    return "\n".join(lines)


def _spread(values, spread) -> str:
    return f"{spread.mean:.4g}" if len(values) == 1 or spread.min == spread.max else \
        f"{spread.mean:.4g} [{spread.min:.4g}, {spread.max:.4g}]"


def validation_summary(v: Validation) -> list[str]:
    """The held-out validation's lines: per design the in-run bracket beside the held-out
    R* at both ends (mean [min, max] over the seeds), the improvement, the winner's curse."""
    lines = [f"held-out        {len(v.seeds)} fresh seeds x {v.samples} samples, {v.iterations} iterations "
             f"(resolution {v.resolution:.3g}), {v.simulations} simulations; R* lower / upper end, "
             "mean [min, max] over the seeds"]
    for d in v.designs:
        in_run = "not in the run" if d.in_run is None else f"in-run {d.in_run:.4g}-{d.in_run_upper:.4g}"
        lines.append(f"  {d.label:<13} {_fmt_params(d.parameters)}: held-out {_spread(d.radius, d.lower)} / "
                     f"{_spread(d.radius_upper, d.upper)} ({in_run})")
        if d.errors:  # scored 0 at those seeds
            lines.append(f"{'':16}not evaluated at some seeds (R* 0 there): {d.errors[0][:160]}")
    rec, default = v.designs[v.recommended], v.designs[v.default]
    if v.recommended == v.default:
        lines.append(f"improvement     none held out: the default design measures highest ({_spread(default.radius, default.lower)})")
    else:
        lines.append(f"improvement     {v.improvement.mean:+.4g} (min {v.improvement.min:+.4g}, max "
                     f"{v.improvement.max:+.4g} over {len(v.seeds)} seeds) in held-out R* of {rec.label} over the "
                     "default, lower ends")
    for d in v.designs:
        if d.optimistic:
            lines.append(f"winner's curse  {d.label}: in-run R* {d.in_run:.4g} exceeds every held-out lower end "
                         f"(max {d.lower.max:.4g}): its in-run score was optimistic")
    return lines


class SimulationPlan:
    """The simulations a variance study will run, for its time estimate: at first
    ``2 n_s n_i`` a run (the critical strategy's budget, plus a few checks it does not count);
    once all runs of a samples value finished, the groups still to come are scaled by what
    the last group took against that (larger ``n_s`` use less of it, so the estimate errs
    long)."""

    def __init__(self, samples: list[int], repeats: int, iterations: int):
        self.repeats, self.iterations = repeats, iterations
        self.caps = {n: 2 * n * iterations * repeats for n in samples}
        self.used: dict[int, int] = {}     # simulations of the groups that finished
        self.runs = dict.fromkeys(samples, 0)
        self.scale = 1.0

    def total(self) -> float:
        return sum(self.used.get(n, cap * self.scale) for n, cap in self.caps.items())

    def run_done(self, samples: int, bar) -> None:
        self.runs[samples] += 1
        if self.runs[samples] == self.repeats:  # the group is complete: what it really took
            before = sum(self.used.values())
            self.used[samples] = int(bar.n - before)
            self.scale = self.used[samples] / self.caps[samples]
            bar.set_total(self.total())


def cmd_variance(args) -> int:
    """Spread of R* over seeds against samples per radius (to choose n_s)."""
    experiment, params = _experiment(args, starts_as_defaults=False)
    samples = _ints(args.samples, "--samples")
    plan = SimulationPlan(samples, args.repeats, args.iterations or experiment.minrad.iterations)
    with make_pool(args.workers or experiment.minrad.workers) as pool, \
            progress(plan.total(), f"variance {experiment.name}", args.quiet, "sim") as bar:
        study = radius_spread(experiment, pool, samples, args.repeats, parameters=params, iterations=args.iterations,
                              seed=args.seed, on_trial=lambda _n: bar.update(1),
                              on_run=lambda n, *_: plan.run_done(n, bar), should_stop=terminating)
    exit_if_terminating()
    plot = None
    if args.plot:
        from ..core.optimize.plots import plot_variance

        plot = str(plot_variance(study, args.plot))
    if args.json:
        print(json.dumps({**study.to_dict(), "plot": plot}, indent=1))
        return 0
    print(f"experiment {study.experiment}, {_fmt_params(study.parameters) or 'no parameters'}, "
          f"{study.iterations} iterations, seeds {study.seeds[0]}..{study.seeds[-1]}")
    print(f"{'n_s':>5} {'mean':>8} {'std':>8} {'min':>8} {'max':>8} {'IQR':>8} {'sims/run':>9}")
    for r in study.rows:
        print(f"{r.samples:>5} {r.mean:>8.4f} {r.std:>8.4f} {r.min:>8.4f} {r.max:>8.4f} {r.iqr:>8.4f} "
              f"{r.mean_simulations:>9.1f}")
    if plot:
        print(f"plot {plot}")
    return 0


def add_optimize_commands(subparsers) -> None:
    """Register ``optimize`` and ``variance`` on the ``robustness`` subparsers."""
    p = add_command(subparsers, "optimize", cmd_optimize, "maximise R* over the design parameters (grid or CMA-ES)")
    experiment_args(p)
    p.add_argument("also", nargs="*", metavar="MORE_EXPERIMENTS",
                   help="more experiments on the same design parameters: the score is the minimum R* over all "
                        "(each on its own disturbances; --set applies to every one)")
    p.add_argument("--method", help="cmaes or grid (default: the experiment's optimize.method)")
    p.add_argument("--budget", type=int, help="maximum robustness evaluations")
    p.add_argument("--resolution", help="grid points per parameter: N or N,M,... (1 keeps a parameter at its default)")
    p.add_argument("--sigma0", type=float, help="CMA-ES initial step size in normalised P (0, 1]")
    p.add_argument("--popsize", type=int, help="CMA-ES population (default pycma's 4 + 3 ln m); grid batch size")
    p.add_argument("--samples", type=int, help="minRad samples per radius n_s")
    p.add_argument("--iterations", type=int, help="minRad bisection iterations n_i")
    p.add_argument("--seed", type=int, help="random seed (>= 0)")
    p.add_argument("--generations", type=int, help="stop after this many generations")
    p.add_argument("--max-time", type=float, help="stop after this many seconds (checked between generations)")
    p.add_argument("--log-mode", help="per-candidate MCAP logs: off, trials, failures or all")
    p.add_argument("--out", help="run directory (default: a new one under out/optimize)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run in DIR")
    p.add_argument("--landscape", metavar="RESULT_JSON", help="a grid run's result.json to draw the CMA-ES path over")
    for row in VALIDATION_SETTINGS.values():
        p.add_argument(row.flag, dest=row.name, type=int, help=row.help())
    p.add_argument("--tie-break", action="store_true",
                   help="break ties of the quantised R* by simulations survived (see docs/optimization.md)")
    p = add_command(subparsers, "variance", cmd_variance, "spread of R* over seeds against samples per radius")
    experiment_args(p)
    p.add_argument("--samples", required=True, help="samples per radius to compare, e.g. 4,8,16,32")
    p.add_argument("--repeats", type=int, default=10, help="seeds per samples value (>= 2, default 10)")
    p.add_argument("--iterations", type=int, help="minRad bisection iterations n_i")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--plot", metavar="PNG", help="save the spread plot")
