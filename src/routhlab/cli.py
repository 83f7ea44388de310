"""The ``routhlab`` command: a thin layer over the public API.

MODEL is a builder name followed by its options (``hinged-pair --length 0.005 --metric paper
--hinge-mass 0.1``) or the path of a TOML model file. Vectors are comma-separated.
"""

from __future__ import annotations

import inspect
import json
import math
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from .model import BUILDERS, Lamina, Model, ModelError, Polygon, Rod, load_model
from .paper import DEFAULT_EQUILIBRIUM

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="routhlab: planar multibody spacecraft in central gravity.")
_EXTRA = {"allow_extra_args": True, "ignore_unknown_options": True}


def _version(value: bool) -> None:
    if value:
        from . import __version__
        typer.echo(f"routhlab {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print routhlab's version and exit")) -> None:
    """routhlab: planar multibody spacecraft in central gravity."""


class UsageError(Exception):
    pass


def _parse_value(text: str, default):
    if isinstance(default, str):
        return text
    if ";" in text:   # a list of tuples: "1,0.001,0;1,-0.001,0"
        try:
            return [_entries(group) for group in _split(text, ";")]
        except ValueError:
            raise UsageError(f"expected groups of comma-separated numbers, separated by ';' (got {text!r})") from None
    if isinstance(default, (list, tuple)) or "," in text:
        try:
            return _entries(text)
        except ValueError:
            raise UsageError(f"expected comma-separated numbers (got {text!r})") from None
    if text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
        raise UsageError(f"must be a finite number (got {text!r})")
    try:
        v = _number(text)
    except (ValueError, SyntaxError, TypeError, KeyError, ZeroDivisionError, OverflowError, RecursionError):
        raise UsageError(f"expected a number (got {text!r}): e.g. 0.5, 1e-3, pi, pi/6") from None
    if not math.isfinite(v):
        raise UsageError(f"must be a finite number (got {text!r} = {v})")
    return v


def _split(text: str, sep: str = ",") -> list[str]:
    """``text`` split at ``sep``; an empty entry is refused (``1,,1`` and ``1,`` are typos: they were
    read as [1, 1] and [1], a list shorter than written)."""
    parts = [v.strip() for v in text.split(sep)]
    if any(v == "" for v in parts):
        raise UsageError(f"{text!r} has an empty entry between {sep!r}s: give every entry (e.g. 1{sep}0.5{sep}1)")
    return parts


def _entries(text: str) -> list[float]:
    vals = [float(v) for v in _split(text)]
    if not all(math.isfinite(v) for v in vals):     # '1,nan' passed as [1, nan]
        raise UsageError(f"{text!r}: every entry must be a finite number")
    return vals


def _number(text: str) -> float:
    """A number written as a float or a little arithmetic of floats and pi (``pi/6``, ``2*pi/3``)."""
    import ast
    import operator as op
    ops = {ast.Add: op.add, ast.Sub: op.sub, ast.Mult: op.mul, ast.Div: op.truediv, ast.USub: op.neg, ast.UAdd: op.pos}

    def ev(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id.lower() in ("pi", "π"):
            return math.pi
        if isinstance(node, ast.BinOp):
            return ops[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp):
            return ops[type(node.op)](ev(node.operand))
        raise ValueError(text)
    return ev(ast.parse(text.strip().replace("π", "pi"), mode="eval").body)


def parse_model(spec: str, options: list[str]) -> Model:
    """Build the model named by ``spec`` (builder name or TOML path) with CLI ``options``."""
    path = Path(spec)
    if spec.endswith(".toml") or path.is_file():
        if options:
            raise UsageError(f"a model file takes no builder options (got {' '.join(options)})")
        return load_model(path)
    name = spec.replace("-", "_")
    if name not in BUILDERS:
        raise UsageError(f"unknown model {spec!r}: give a TOML file or one of "
                         f"{', '.join(b.replace('_', '-') for b in BUILDERS)}")
    fn = BUILDERS[name]
    params = inspect.signature(fn).parameters
    kwargs = {}
    i = 0
    while i < len(options):
        opt = options[i]
        if not opt.startswith("--"):
            raise UsageError(f"unexpected argument {opt!r} for model {spec!r}")
        key, _, val = opt[2:].partition("=")
        if not val:
            if i + 1 >= len(options):
                raise UsageError(f"option --{key} of model {spec!r} needs a value")
            val = options[i + 1]
            i += 1
        i += 1
        arg = key.replace("-", "_")
        if arg not in params:
            valid = ", ".join("--" + p.replace("_", "-") for p in params)
            raise UsageError(f"model {spec!r} has no option --{key}; its options are {valid}")
        try:
            kwargs[arg] = _parse_value(val, params[arg].default)
        except UsageError as exc:
            raise UsageError(f"--{key} {val!r} of model {spec!r}: {exc}") from None
    return fn(**kwargs)


def _console(stderr: bool = False) -> Console:
    """A console whose tables are never cut: at a terminal its own width; elsewhere (a pipe, a file,
    CI) 200 columns unless COLUMNS says otherwise (rich's default of 80 cut cells to "degener…")."""
    import os
    con = Console(stderr=stderr)
    if not con.is_terminal and "COLUMNS" not in os.environ:
        con = Console(stderr=stderr, width=200)
    return con


def _compiled(m: Model, function: str | None = None) -> bool:
    """Whether the kernel cache holds machine code of ``m``'s kernels (its entry point ``function``,
    e.g. ``advance_gauss``, or any) — a first call that finds none compiles."""
    from .mechanics.codegen import _module_key, cache_dir
    modname = f"routhlab_kernels_{_module_key(m).replace('-', '_')}"
    d = cache_dir() / "kernels"
    if not (d / f"{modname}.py").is_file():
        return False
    return any((d / "__pycache__").glob(f"{modname}.{function or '*'}-*.nbi"))


#: measured on a 2-core machine (session 10): the first simulate of the hinged pair (3 coordinates)
#: 39 s with an empty cache, a second scheme 25 s more; the 3-link chain (4 coordinates) 76 s
_COMPILE_GUESS = {1: "10 s", 2: "20 s", 3: "30–60 s", 4: "1–2 min"}


def _compile_notice(m: Model, function: str | None = None, what: str = "") -> None:
    """Say on stderr, before a first use compiles, that it does and roughly how long it takes."""
    try:
        cold = not _compiled(m, function)
    except Exception:       # an unreadable cache: the compile itself will say so
        return
    if cold:
        from .mechanics.codegen import cache_dir
        guess = _COMPILE_GUESS.get(m.n, "several minutes")
        _console(stderr=True).print(f"compiling the kernels of {m.name}{what} (first use on this machine; roughly "
                                    f"{guess}; kept in {cache_dir()}, later runs start at once)", highlight=False)


class _stages:
    """Report a long command's stages: a spinner line at a terminal; elsewhere (a log, CI) one line
    per stage with the seconds since the start."""

    def __init__(self, con, what: str):
        self.con, self.what = con, what

    def __enter__(self):
        import time
        self.t0 = time.perf_counter()
        if self.con.is_terminal:
            self.status = self.con.status(self.what)
            self.status.__enter__()
            return lambda msg: self.status.update(f"{self.what}: {msg}")
        self.status = None
        return lambda msg: self.con.print(f"{self.what}: {msg} ({time.perf_counter() - self.t0:.0f} s)",
                                          highlight=False)

    def __exit__(self, *exc):
        if self.status is not None:
            self.status.__exit__(*exc)
        return False


def _fold(t: Table) -> Table:
    """Cells too wide for their column wrap onto the next line instead of ending in "…"."""
    for c in t.columns:
        c.overflow = "fold"
    return t


def _fail(msg: str, code: int = 2):
    from rich.markup import escape
    # escaped: a message's own brackets ("routhlab[plot]", "masses[0]") are text, not rich markup
    _console(stderr=True).print(f"[bold red]error:[/] {escape(msg)}", highlight=False)
    if _JSON["command"] is not None:    # --json: the error is a document too (result null), stdout stays JSON
        _emit(None, error=msg)
    raise typer.Exit(code)


#: the version of the --json envelope (docs/cli.md "JSON output")
SCHEMA = "routhlab.cli/1"
_JSON: dict = {"command": None}


def _json_mode(command: str, on: bool) -> None:
    """Start a command: with ``--json`` its result and any error go to stdout as one envelope."""
    _JSON["command"] = command if on else None


def jsonable(v):
    """A value as strict JSON: complex numbers as [re, im], non-finite floats as the strings "inf",
    "-inf", "nan", arrays as lists, paths as text."""
    import numpy as np
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (complex, np.complexfloating)):
        return [jsonable(float(v.real)), jsonable(float(v.imag))]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, Path):
        return str(v)
    return v


def _emit(result, error: str | None = None) -> None:
    """The one --json envelope: {routhlab_version, schema, command, argv, result[, error]}."""
    from . import __version__
    doc = {"routhlab_version": __version__, "schema": SCHEMA, "command": _JSON["command"], "argv": sys.argv[1:],
           "result": result}
    if error is not None:
        doc["error"] = error
    _JSON["command"] = None
    sys.stdout.write(json.dumps(jsonable(doc), indent=1, allow_nan=False, ensure_ascii=False) + "\n")


def _json_option():
    return typer.Option(False, "--json", help="one JSON document on stdout (the envelope of docs/cli.md)")


def _model(ctx: typer.Context, spec: str) -> Model:
    try:
        return parse_model(spec, list(ctx.args))
    except (UsageError, ModelError) as exc:
        _fail(str(exc))


@app.command()
def models(builder: str = typer.Argument(None, help="one builder (default: all of them)"),
        as_json: bool = _json_option()):
    """The model builders and their options (the MODEL argument of every command; a TOML file is
    the other way to give a model, see docs/model-files.md).

    Example: routhlab models hinged-pair
    """
    _json_mode("models", as_json)
    names = list(BUILDERS)
    if builder is not None:
        name = builder.replace("-", "_")
        if name not in BUILDERS:
            _fail(f"unknown model {builder!r}: choose one of {', '.join(b.replace('_', '-') for b in BUILDERS)}")
        names = [name]
    if as_json:
        _emit({"builders": [_builder_data(n) for n in names]})
        return
    con = _console()
    for name in names:
        _print_builder(con, name)


def _builder_data(name: str) -> dict:
    fn = BUILDERS[name]
    doc = inspect.getdoc(fn) or ""
    return {"name": name.replace("_", "-"), "function": f"routhlab.models.{name}",
            "summary": doc.splitlines()[0] if doc else "",
            "options": [{"option": "--" + p.name.replace("_", "-"), "keyword": p.name,
                         "default": None if p.default is inspect.Parameter.empty else repr(p.default)}
                        for p in inspect.signature(fn).parameters.values()]}


def _print_builder(con, name: str) -> None:
    fn = BUILDERS[name]
    doc = inspect.getdoc(fn) or ""
    con.print(f"[bold]{name.replace('_', '-')}[/]: {doc.splitlines()[0] if doc else ''}", highlight=False)
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    t.add_column("option")
    t.add_column("default")
    for p in inspect.signature(fn).parameters.values():
        default = "" if p.default is inspect.Parameter.empty else repr(p.default)
        t.add_row("--" + p.name.replace("_", "-"), default)
    con.print(_fold(t))
    con.print(f"  e.g. routhlab show {name.replace('_', '-')}"
              + {"hinged_pair": " --hinge-mass 0.1", "dumbbell": " --wheel 0.01",
                 "chain": " --masses 1,1,1 --lengths 0.005", "point_mass": "",
                 "rigid_body": " --moments 2e-6,5e-7,0"}.get(name, ""), highlight=False)


@app.command(context_settings={**_EXTRA, "help_option_names": []})
def show(ctx: typer.Context, model: str = typer.Argument(None, help="builder name with options, or a TOML file"),
         help_: bool = typer.Option(False, "--help", "-h", help="show this help; after a builder name, also that "
                                                                "builder's options"),
        as_json: bool = _json_option()):
    """What the model is: coordinates, parts, parameters.

    Example: routhlab show hinged-pair --hinge-mass 0.1   (or a file: routhlab show examples/three_link_chain.toml;
    a builder's options: routhlab show hinged-pair --help)
    """
    _json_mode("show", as_json)
    if help_ or "--help" in ctx.args or "-h" in ctx.args:
        typer.echo(ctx.get_help())
        name = (model or "").replace("-", "_")
        if name in BUILDERS:
            typer.echo("")
            _print_builder(_console(), name)
        raise typer.Exit()
    if model is None:
        _fail("show needs a MODEL: a builder name (routhlab models lists them) or a TOML file")
    m = _model(ctx, model)
    rows, gravity = _parts(m)
    if as_json:
        _emit({"name": m.name, "mu": m.mu, "coordinates": list(m.coordinates), "q": list(m.q_names),
               "parameters": {k: (v if isinstance(v, (int, float, str, bool, list)) or v is None else repr(v))
                              for k, v in m.parameters.items()},
               "parts": [dict(zip(("kind", "name", "value", "where"), r)) for r in rows],
               "gravity": ["point masses exact", *gravity], "total_mass": m.total_mass, "extent": m.extent,
               "key": m.key, "model": m.to_data()})
        return
    con = _console()
    con.print(f"[bold]{m.name}[/]  μ = {m.mu:g}   reduced coordinates x = ({', '.join(m.coordinates)}),"
              f" full q = ({', '.join(m.q_names)})", highlight=False)
    if m.parameters:
        con.print("parameters: " + ", ".join(f"{k}={v}" for k, v in m.parameters.items()), highlight=False)
    t = Table(title="parts")
    for col in ("kind", "name", "value", "where (orbit frame, from the base point)"):
        t.add_column(col)
    for r in rows:
        t.add_row(*r)
    con.print(_fold(t))
    con.print("gravity: point masses exact" + "".join(f"; {g}" for g in gravity), highlight=False)
    con.print(f"total mass {m.total_mass:g}, extent {m.extent:g}, model key {m.key}", highlight=False)


def _parts(m):
    """The rows of ``show``'s parts table and how each extended part feels gravity."""
    rows, gravity = [], []
    row = lambda *r: rows.append(r)     # noqa: E731
    for pm in m.masses:
        path = " + ".join(f"{s.length:g}·u({_angle(s.angle)})" for s in pm.path) or "base point"
        if isinstance(pm.shape, Rod):
            row("uniform rod", pm.name, f"m = {pm.mass:g}, length {pm.shape.length:g}",
                      f"centre {path}, along u({_angle(pm.shape.angle)})")
            gravity.append(f"{pm.name or 'rod'}: exact (closed-form potential of a uniform segment)")
        elif isinstance(pm.shape, Lamina):
            jxx, jyy, jxy = pm.shape.moments
            row("rigid body", pm.name, f"m = {pm.mass:g}, J = ({jxx:g}, {jyy:g}, {jxy:g})",
                      f"centre {path}, ξ axis along u({_angle(pm.shape.angle)})")
            rho = (pm.inertia / pm.mass) ** 0.5
            gravity.append(
                f"{pm.name or 'body'}: MacCullagh expansion to order 2 (quadrupole); first neglected term "
                f"O(μ m ρ³/R⁴), ρ = √((Jxx+Jyy)/m) = {rho:.3g}: ≈ {rho ** 3:.1e}/R³ of its point-mass term, "
                f"{rho:.1e}/R of the gravity-gradient term kept (R the distance of its centre)"
                if pm.shape.order == 2 else
                f"{pm.name or 'body'}: point mass at its centre (order 0: no gravity-gradient torque)")
        elif isinstance(pm.shape, Polygon):
            row("uniform plate", pm.name, f"m = {pm.mass:g}, {len(pm.shape.vertices)}-gon, area {pm.shape.area:g}",
                f"centre {path}, ξ axis along u({_angle(pm.shape.angle)})")
            gravity.append(f"{pm.name or 'plate'}: exact (closed-form potential of a uniform polygon, its edges' "
                           "atanh terms with the monopole and first moment taken out analytically)")
        else:
            row("point mass", pm.name, f"m = {pm.mass:g}", path)
    for b in m.bodies:
        row("rotational inertia", b.name, f"I = {b.inertia:g}", f"angle {_angle(b.angle)}")
        gravity.append(f"{b.name or 'inertia'}: rotational inertia only (its mass, if any, is a point mass: "
                       "no gravity-gradient torque)")
    for s in m.springs:
        row("torsion spring", s.name, f"k = {s.stiffness:g}", f"½k({_angle(s.angle)} − {s.rest_angle:g})²")
    for k, v in m.coordinate_inertia.items():
        row("coordinate inertia", k, f"{v:g}", f"½·{v:g}·{k}'² (paper-printed metric)")
    return rows, gravity


def _angle(a) -> str:
    terms = []
    for k, c in a.coefficients.items():
        terms.append(k if c == 1 else f"-{k}" if c == -1 else f"{c:g}·{k}")
    s = " + ".join(terms).replace("+ -", "- ") or "0"
    if a.offset:
        s += f" + {a.offset:.6g}"
    return s


@app.command(context_settings=_EXTRA)
def formulas(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
             latex: bool = typer.Option(False, "--latex", help="print LaTeX"),
             as_json: bool = _json_option(),
             simplify: bool = typer.Option(True, "--simplify/--no-simplify", help="simplify the closed forms")):
    """Closed forms: M, V, p, g_νν, and the Routh-reduced h, A, B, V_p.

    Example: routhlab formulas hinged-pair --metric paper --latex
    """
    _json_mode("formulas", as_json)
    import sympy as sp

    from .mechanics.symbolic import derive

    m = _model(ctx, model)
    S = derive(m)
    forms = S.closed_forms(simplify=simplify)
    names = {"M": "M", "V": "V", "p": "p", "g_nunu": r"g_{\nu\nu}", "A": "A", "h": "h", "B": "B", "V_p": "V_p"}
    if as_json:
        doc = {"model": m.name, "coordinates": list(m.coordinates), "q": list(m.q_names),
               "parameters": {str(k): v for k, v in S.display_values.items()},
               "formulas": {k: {"latex": sp.latex(v), "text": str(v)} for k, v in forms.items()}}
        _emit(doc)
        return
    if latex:
        for k, v in forms.items():
            sys.stdout.write(f"{names[k]} = {sp.latex(v)}\n\n")
        return
    con = _console()
    con.print(f"[bold]{m.name}[/]: q = ({', '.join(m.q_names)}); parameters "
              + ", ".join(f"{k} = {v:g}" for k, v in S.display_values.items()), highlight=False)
    for k, v in forms.items():
        con.rule(names[k].replace("\\", "").replace("{", "").replace("}", ""))
        con.print(sp.pretty(v, use_unicode=True, wrap_line=False), highlight=False, soft_wrap=True)


def _spec(s) -> str:
    import numpy as np

    if not np.isfinite(s):
        return "∞"
    if abs(s.imag) < 1e-12:
        return f"{s.real:+.5g}"
    if abs(s.real) < 1e-12:
        return f"{s.imag:+.5g}i"
    return f"{s.real:+.4g}{s.imag:+.4g}i"


@app.command(context_settings=_EXTRA)
def equilibria(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
               radius: float = typer.Option(None, "--radius", help="orbit radius of the base point"),
               momentum: float = typer.Option(None, "--momentum", help="conserved momentum p"),
               lock: str = typer.Option(None, "--lock", help="at a singular chart, also analyse with this hinge locked"),
               samples: int = typer.Option(3, "--samples", min=1, help="members shown per family"),
               family: str = typer.Option(None, "--family", help="with --at: one member of this family (e.g. x4)"),
               at: str = typer.Option(None, "--at", help="with --family: the member where COORD=VALUE "
                                                         "(e.g. alpha=pi/6)"),
               as_json: bool = _json_option()):
    """Every relative equilibrium with its spectrum and stability verdict.

    Example: routhlab equilibria hinged-pair --hinge-mass 0.1 --radius 1
    (one member of a family: routhlab equilibria hinged-pair --metric paper --radius 1 --family x4 --at alpha=pi/6)
    """
    _json_mode("equilibria", as_json)
    import numpy as np

    from .equilibria import EquilibriumError, relative_equilibria
    from .equilibria.solve import wrap as _wrap

    m = _model(ctx, model)
    if (radius is None) == (momentum is None):
        _fail("give exactly one of --radius R or --momentum P")
    if (family is None) != (at is None):
        _fail("--family and --at go together: --family x4 --at alpha=0.5236")
    try:
        _compile_notice(m)
        eqs = relative_equilibria(m, radius=radius, momentum=momentum, lock=lock, samples=samples)
    except (EquilibriumError, ModelError, ValueError) as exc:
        _fail(str(exc))
    if family is not None:
        fam = [f for f in eqs.families if f.label == family]
        if not fam:
            _fail(f"--family {family!r}: not a family here; the families are "
                  f"{sorted(f.label for f in eqs.families) or 'none (only isolated equilibria)'}")
        key, eq_, val = at.partition("=")
        if not eq_:
            _fail(f"--at {at!r}: write COORD=VALUE, e.g. --at {m.coordinates[-1]}=pi/6")
        try:
            value = _parse_value(val, None)
            if isinstance(value, list):
                raise UsageError(f"one value, not {len(value)} (got {val!r})")
            member = fam[0].at(**{key.strip(): float(value)})
        except (ValueError, UsageError) as exc:
            _fail(f"--at {at!r}: {exc}")
        eqs = [member]
    if as_json:
        _emit([e.to_dict() for e in eqs])       # DESIGN.md §6: the equilibria JSON is a list of objects
        return
    con = _console()
    if family is None:
        con.print(f"[bold]{m.name}[/] at {eqs.problem} {eqs.value:g}: {eqs.message}", highlight=False)
    else:
        con.print(f"[bold]{m.name}[/]: the member of family {family} at {at}", highlight=False)
    t = Table()
    for c in ("family", "x = (" + ", ".join(m.coordinates) + ")", "ω", "p", "eig K", "spectrum", "verdict"):
        t.add_column(c)
    for e in eqs:
        fin = [s for s in e.spectrum if np.isfinite(s)]
        ninf = int(np.sum(np.isinf(e.spectrum.real)))
        nund = int(np.sum(np.isnan(e.spectrum.real)))
        spec = ", ".join([_spec(s) for s in fin] + ([f"∞×{ninf}"] if ninf else [])
                         + ([f"undetermined×{nund}"] if nund else []))
        t.add_row(e.family, ", ".join(f"{v:.6g}" for v in e.x), f"{e.orbital_rate:.10g}", f"{e.momentum:.10g}",
                  ", ".join(f"{v:.3g}" for v in e.hessian_eigenvalues), spec, e.verdict)
    con.print(_fold(t))
    for f in getattr(eqs, "families", ()):
        # angles wrapped into (−π, π], as the equilibria themselves are printed
        ends = "; ".join("(" + ", ".join(f"{v:.6g}" for v in np.concatenate([x[:1], _wrap(x[1:])])) + ")"
                         for x in f.ends) or "none (closed loop)"
        con.print(f"family {f.label}: {len(f.points)} traced points, ends at {ends}", highlight=False)
    shown = set()
    for e in eqs:
        if e.family in shown:
            continue
        shown.add(e.family)
        con.print(f"[bold]{e.family}[/] {e.verdict}: {e.reason}", highlight=False)
        if e.locked is not None:
            con.print(f"   locked ({e.lock}): {e.locked.verdict}: {e.locked.reason}", highlight=False)


def _pick(eqs, equilibrium: str, index: int):
    """Member ``index`` of the equilibria labelled ``equilibrium`` (--equilibrium, --index)."""
    index = 0 if index is None else index
    match = [e for e in eqs if e.family == equilibrium]
    if not match:
        _fail(f"--equilibrium {equilibrium!r}: no such equilibrium; found {sorted({e.family for e in eqs})}")
    if not 0 <= index < len(match):
        _fail(f"--index {index}: {equilibrium} has {len(match)} member(s)")
    return match[index]


@app.command("normal-form", context_settings=_EXTRA)
def normal_form_(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
                 radius: float = typer.Option(None, "--radius", help="orbit radius of the base point"),
                 momentum: float = typer.Option(None, "--momentum", help="conserved momentum p"),
                 equilibrium: str = typer.Option(..., "--equilibrium", help="family label (x1…x5 for the hinged pair)"),
                 index: int = typer.Option(None, "--index", help="which member when the label has several (default 0)"),
                 order: int = typer.Option(4, "--order", min=2, max=10, help="normalisation order N (2 … 10; the work grows like the number of monomials of degree ≤ N in 2n variables)"),
                 as_json: bool = _json_option()):
    """Birkhoff(–Gustavson) normal form at one relative equilibrium: Z, resonances, verdict.

    Example: routhlab normal-form hinged-pair --metric paper --radius 1 --equilibrium x3 --order 4
    """
    _json_mode("normal-form", as_json)
    from .equilibria import EquilibriumError, relative_equilibria
    from .normalform import NormalFormError
    from .normalform.stability import nonlinear_stability

    m = _model(ctx, model)
    if (radius is None) == (momentum is None):
        _fail("give exactly one of --radius R or --momentum P")
    if order < 2:
        _fail(f"--order must be ≥ 2 (got {order})")
    try:
        eqs = relative_equilibria(m, radius=radius, momentum=momentum)
    except (EquilibriumError, ModelError, ValueError) as exc:
        _fail(str(exc))
    e = _pick(eqs, equilibrium, index)
    try:
        ns = nonlinear_stability(m, e.x, e.momentum, order)
    except (NormalFormError, ValueError) as exc:
        _fail(f"{equilibrium}: {exc}")
    nf = ns.normal_form
    doc = {"model": m.name, "equilibrium": equilibrium, "x": e.x.tolist(), "momentum": e.momentum,
           **ns.to_dict(), "terms": nf.terms()}
    if as_json:
        _emit(doc)
        return
    con = _console()
    con.print(f"[bold]{m.name}[/] {equilibrium} at x = ({', '.join(f'{v:.8g}' for v in e.x)}), p = {e.momentum:.10g}",
              highlight=False)
    t = Table("pair", "kind", "frequency", "Krein / σ")
    for j, (k, w, sg) in enumerate(zip(nf.kinds, nf.frequencies, nf.linear.signs)):
        t.add_row(str(j + 1), k, f"{w:.10g}", f"{sg:+.0f}" if k in ("elliptic", "nilpotent") else "")
    con.print(_fold(t))
    con.print(f"resonances up to order {order}: {nf.resonances() or 'none'}; degree of resonance {nf.degree_of_resonance()}",
              highlight=False)
    con.print(f"Z (real normal coordinates Q, P) = {nf.format(max_terms=40)}", highlight=False)
    if ns.centre is not None and ns.centre.leading is not None:
        con.print(f"V_p on the centre directions: {ns.centre.format()}  ({ns.centre.kind})", highlight=False)
    for c in ns.corollary1:
        con.print(f"Corollary 1: {c.statement}", highlight=False)
    con.print(f"[bold]verdict[/]: {ns.verdict} ({'proved' if ns.proved else 'not proved'}) — {ns.reason}", highlight=False)


@app.command("continue", context_settings=_EXTRA)
def continue_(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
              param: str = typer.Option(..., "--param", help="builder keyword, or radius / momentum"),
              start: float = typer.Option(..., "--from", help="start value"),
              stop: float = typer.Option(..., "--to", help="end value"),
              radius: float = typer.Option(None, "--radius", help="orbit radius (default 1 unless --param radius)"),
              momentum: float = typer.Option(None, "--momentum", help="momentum instead of radius"),
              steps: int = typer.Option(200, "--steps", min=1, help="nominal number of points"),
              equilibrium: str = typer.Option(None, "--equilibrium", help="follow only this label"),
              out: Path = typer.Option(None, "--out", help="CSV file of every point"),
              as_json: bool = _json_option()):
    """Follow relative equilibria in a parameter; report folds, branch points, verdict changes.

    Example: routhlab continue hinged-pair --hinge-mass 0.1 --param hinge_mass --from 0.1 --to 0.01 --out x.csv
    """
    _json_mode("continue", as_json)
    from .equilibria import EquilibriumError
    from .equilibria.continuation import continue_equilibria, write_csv

    m = _model(ctx, model)
    if out is not None:
        _check_out("--out", out, replaces={"continuation-csv"}, what="a continuation table")
    if radius is None and momentum is None and param not in ("radius", "momentum"):
        radius = 1.0
    try:
        _compile_notice(m)
        branches = continue_equilibria(m, param, start, stop, radius=radius, momentum=momentum, steps=steps,
                                       equilibrium=equilibrium)
    except (EquilibriumError, ModelError, ValueError) as exc:
        _fail(str(exc))
    if out is not None:
        write_csv(branches, out, m.coordinates)
    if as_json:
        doc = [{"equilibrium": b.label, "parameter": b.parameter, "status": b.status, "message": b.message,
                "events": b.events, "values": b.values.tolist(), "x": b.x.tolist(),
                "verdicts": [p.verdict for p in b.points]} for b in branches]
        _emit({"model": m.name, "parameter": param, "branches": doc, "out": out})
        return
    con = _console()
    t = Table(title=f"{m.name}: continuation in {param} from {start:g} to {stop:g}")
    for c in ("equilibrium", "points", "status", f"{param} reached", "verdict at start → end", "events"):
        t.add_column(c)
    for b in branches:
        ev = "; ".join(f"{e['kind']} at {e['value']:.6g}" + (f" ({e['from']} → {e['to']})" if "from" in e else "")
                       for e in b.events) or "—"
        v = f"{b.points[0].verdict} → {b.points[-1].verdict}" if b.points else "—"
        reached = f"{b.points[-1].value:.6g}" if b.points else "—"
        t.add_row(b.label, str(len(b.points)), b.status if b.points else b.message, reached, v, ev)
    con.print(_fold(t))
    if out is not None:
        con.print(f"wrote {out}")


def _floats(name: str, text: str) -> list[float]:
    try:
        vals = [float(v) for v in _split(text)]
    except UsageError as exc:
        _fail(f"--{name}: {exc}")
    except ValueError:
        _fail(f"--{name} must be comma-separated numbers (got {text!r})")
    if not all(math.isfinite(v) for v in vals):      # before any compiling or its notice
        _fail(f"--{name} {text}: every entry must be a finite number")
    return vals


@app.command(context_settings=_EXTRA)
def simulate(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
             x0: str = typer.Option(..., "--x0", help="initial x, comma-separated (r, attitude, shape...)"),
             xdot0: str = typer.Option(..., "--xdot0", help="initial rates of x"),
             nu_dot0: float = typer.Option(None, "--nu-dot0", help="initial orbital rate ν̇ (p from eq. 47)"),
             momentum: float = typer.Option(None, "--momentum", help="the momentum p instead of --nu-dot0"),
             t_end: float = typer.Option(..., "--t-end", help="end time (the model's time unit; not a whole number "
                                                              "of steps: the steps are shortened a little, with a note)"),
             dt: float = typer.Option(..., "--dt", help="time step"),
             method: str = typer.Option("midpoint", "--method",
                                        help="discrete_routh | midpoint | composition4/6/8 | gauss2/4/…/12/16 "
                                             "(Gauss–Legendre, named by order) | unreduced_midpoint | reference"),
             save_every: int = typer.Option(1, "--save-every", help="keep every k-th step in the file (the last "
                                                                        "state always)"),
             out: Path = typer.Option(..., "--out", help="netCDF file (written chunk by chunk)"),
             resume: bool = typer.Option(False, "--resume", help="continue the run stored in --out"),
             feedback: Path = typer.Option(None, "--feedback",
                                           help="closed loop: a JSON written by `routhlab control lqr --json`"),
             control: Path = typer.Option(None, "--control",
                                          help="open loop: a plan written by `routhlab control transfer --out`"),
             tol: float = typer.Option(1e-15, "--tol", help="Newton tolerance (residual scaled per component)"),
             energy_limit: float = typer.Option(0.1, "--energy-limit",
                                                help="stop with status 'energy error' when |E − E₀ − W| exceeds this "
                                                     "fraction of max(|E₀|, |V₀|) (inf: off)"),
             collision_radius: float = typer.Option(None, "--collision-radius",
                                                    help="stop with status 'collision' when a mass comes this close to "
                                                         "the centre (default: 1e-3 of its smallest starting distance)"),
             lock: str = typer.Option(None, "--lock",
                                      help="hold this hinge (or angle combination such as alpha+beta) at its value in "
                                           "--x0 (its rate in --xdot0 must be 0): the rigid model of a singular chart; "
                                           "--x0/--xdot0 keep the unlocked coordinates, the run file the locked ones"),
        as_json: bool = _json_option()):
    """Integrate the reduced dynamics and write a netCDF trajectory.

    Example: routhlab simulate hinged-pair --hinge-mass 0.1 --x0 1,0,3.1416 --xdot0 0,0.01,-0.01
    --nu-dot0 1 --t-end 62.83 --dt 0.01 --method gauss8 --out run.nc
    """
    _json_mode("simulate", as_json)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from .integrators import simulate as run

    for name, v in (("--dt", dt), ("--t-end", t_end)):
        if not (math.isfinite(v) and (v > 0 if name == "--dt" else v >= 0)):
            _fail(f"{name} {v}: must be a finite number {'> 0' if name == '--dt' else '>= 0'}")
    if not t_end / dt < 1e12:
        _fail(f"--t-end {t_end} --dt {dt}: {t_end / dt:.3g} steps; choose a larger --dt or a shorter --t-end")
    _check_out("--out", out, resume)
    m = _model(ctx, model)
    if (nu_dot0 is None) == (momentum is None) and not resume:
        _fail("give exactly one of --nu-dot0 or --momentum")
    x0v, xd0v = _floats("x0", x0), _floats("xdot0", xdot0)
    for flag, v in (("--nu-dot0", nu_dot0), ("--momentum", momentum)):
        if v is not None and not math.isfinite(v):      # before the compile notice (it said "compiling" first)
            _fail(f"{flag} {v}: must be a finite number")
    if lock is not None:
        m, x0v, xd0v = _locked(m, lock, x0v, xd0v)
    force = None
    if feedback is not None:
        from .control import ControlError, feedback_from_data
        try:
            force = feedback_from_data(m, json.loads(Path(feedback).read_text()))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            _fail(f"--feedback {feedback}: cannot read it as JSON ({type(exc).__name__}: {exc}); give the file "
                  "`routhlab control lqr ... --out` wrote")
        except ControlError as exc:
            _fail(f"--feedback {feedback}: {exc}")
    if control is not None:
        from .control import ControlError, load_plan
        try:
            plan_force = load_plan(control, model=m).force()
        except ControlError as exc:
            _fail(f"--control {control}: {exc}")
        force = plan_force if force is None else force + plan_force
    from .integrators import get_method
    try:
        scheme = get_method(method).scheme
    except ValueError as exc:
        _fail(str(exc))
    _compile_notice(m, f"advance_{scheme}" if scheme != "reference" else None, f" for {method}")
    con = _console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                  TimeRemainingColumn(), console=con, transient=True, disable=not con.is_terminal) as bar:
        task = bar.add_task(f"{method}", total=max(1, int(round(t_end / dt))))
        import warnings

        from .integrators import StepAdjusted
        try:
            with warnings.catch_warnings(record=True) as notes:
                warnings.simplefilter("always", StepAdjusted)
                traj = run(m, x0v, xd0v, nu_dot0=nu_dot0,
                           momentum=momentum if nu_dot0 is None else None, t_end=t_end, dt=dt, method=method,
                           save_every=save_every, out=out, resume=resume, force=force, tol=tol,
                           energy_limit=energy_limit, collision_radius=collision_radius,
                           progress=lambda done, total: bar.update(task, completed=done, total=total))
            for w in notes:
                con.print(f"note: {w.message}", highlight=False)
        except (ModelError, ValueError) as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            if Path(out).is_file():
                con.print(f"interrupted: {out} holds every finished chunk; continue with --resume")
            else:
                con.print(f"interrupted before the first chunk was finished: nothing was written to {out}")
            raise typer.Exit(130)
    e = traj.energy
    forced = force is not None and len(e)
    bal = e - e[0] - (traj.work if forced else 0.0)     # with a force: the energy balance E − E₀ − W
    # relative to the run's energy scale max(|E₀|, |V(x₀)|): E₀ = 0 (a parabolic orbit) gave inf
    scale = float(traj.attrs.get("energy_scale", 0.0)) or (abs(float(e[0])) if len(e) else 0.0)
    drift = float(abs(bal).max() / scale) if len(e) and scale > 0 else 0.0 if len(e) else None
    what = ("max energy-balance error |E − E₀ − W| over the energy scale max(|E₀|, |V₀|)" if forced else
            "max energy error over the energy scale max(|E₀|, |V₀|)")
    if as_json:
        last = {k: (getattr(traj, k)[-1] if len(traj.time) else None) for k in ("x", "xdot", "nu", "nu_dot")}
        _emit({"status": traj.status, "message": traj.message, "out": out, "method": traj.method, "dt": traj.dt,
               "saved_states": len(traj.time), "steps_done": int(traj.attrs.get("steps_done", 0)),
               "t_reached": float(traj.time[-1]) if len(traj.time) else None, "coordinates": list(traj.coordinates),
               "final": last, ("energy_balance_error" if forced else "energy_error"): drift})
    else:
        _console().print(f"{traj.status}: {traj.message}\nwrote {out}: {len(traj.time)} saved states, "
                        f"{what} {'—' if drift is None else format(drift, '.3e')}", highlight=False)
    if traj.status != "ok":
        raise typer.Exit(1)


def _locked(m, lock: str, x0: list, xdot0: list):
    """``simulate --lock``: the model with ``lock`` held at its value in x0, and x0, ẋ0 without the
    eliminated coordinate."""
    for name, v in (("--x0", x0), ("--xdot0", xdot0)):
        if len(v) != m.n:
            _fail(f"{name}: {len(v)} values for the {m.n} coordinates ({', '.join(m.coordinates)}) of the unlocked "
                  f"model (--lock removes one afterwards)")
    try:
        angle = m.lock_angle(lock)
    except ModelError as exc:
        _fail(f"--lock {lock}: {exc}")
    coords = m.coordinates
    value, rate = angle.value(coords, x0), angle.rate(coords, xdot0)
    if abs(rate) > 1e-12 * max(1.0, max(abs(v) for v in xdot0)):
        _fail(f"--lock {lock}: its rate from --xdot0 is {rate:.6g}, but a locked joint does not move; give rates "
              f"with ({lock})' = 0")
    try:
        locked = m.locked(lock, value)
    except ModelError as exc:
        _fail(f"--lock {lock}: {exc}")
    keep = [i for i, c in enumerate(coords) if c in locked.coordinates]
    _console(stderr=True).print(f"locked {lock} = {value:.10g}: coordinates ({', '.join(locked.coordinates)})",
                               highlight=False)
    return locked, [x0[i] for i in keep], [xdot0[i] for i in keep]


def _check_out(option: str, out: Path, resume: bool = False, replaces=None, what: str = "") -> None:
    """Refuse an output path that cannot be written, before any computation; with ``replaces`` (the
    kinds of file this command writes), also an existing file of any other kind (integrity.check_replaceable)."""
    import os
    if str(out).strip() in ("", "."):
        _fail(f"{option} {str(out)!r}: give a file name")
    if out.is_dir():
        _fail(f"{option} {out}: is a directory; give a file name inside it")
    parent = out.parent
    for anc in [parent, *parent.parents]:
        if anc.exists():
            if not anc.is_dir():
                _fail(f"{option} {out}: {anc} is a file, not a folder")
            if not os.access(anc, os.W_OK | os.X_OK):
                _fail(f"{option} {out}: the folder {anc} is not writable")
            break
    if out.exists() and not os.access(out, os.W_OK):
        _fail(f"{option} {out}: the file exists and is not writable")
    if replaces is not None and not resume:
        from .integrity import check_replaceable
        try:
            check_replaceable(option, out, replaces, what)
        except ValueError as exc:
            _fail(str(exc))


@app.command()
def plot(run_file: Path = typer.Argument(..., help="a netCDF file written by routhlab simulate or sweep"),
         out: Path = typer.Option(None, "--out", help="image file (default: next to the run, .png)"),
         label: str = typer.Option("x1", "--label", help="atlases: the equilibrium whose verdicts are mapped"),
        as_json: bool = _json_option()):
    """A run: states, energy and momentum error against time. An atlas: verdict map (two
    parameters), bifurcation diagram (one), or ensemble histograms.

    Example: routhlab plot run.nc --out run.png
    """
    _json_mode("plot", as_json)
    from .extras import MissingExtraError, pyplot
    from .integrators import load_trajectory

    try:
        plt = pyplot("routhlab plot")
    except MissingExtraError as exc:
        _fail(str(exc))

    if not run_file.exists():
        _fail(f"plot: no such file {run_file}")
    target = out or run_file.with_suffix(".png")
    if target.exists() and target.resolve() == run_file.resolve():    # the run overwritten by its own plot
        _fail(f"plot --out {target}: that is the file being plotted; give another name (e.g. "
              f"{run_file.with_suffix('.png')})")
    _check_out("--out", target, replaces={"png"}, what="a PNG image")
    if target.suffix.lower() != ".png":
        _fail(f"--out {target}: plot writes PNG images; give a name ending in .png")
    from .ncfile import kind as file_kind
    try:
        kind = file_kind(run_file)
    except Exception as exc:        # not netCDF, empty, cut
        _fail(f"plot {run_file}: not a routhlab run or atlas file ({type(exc).__name__}: {exc})")
    if kind.startswith("atlas"):
        from .analysis import load_atlas
        from .analysis.plots import plot_any
        try:
            atlas = load_atlas(run_file)
        except ValueError as exc:
            _fail(f"plot {run_file}: {exc}")
        labels = json.loads(atlas.attrs.get("paper_labels", "[]"))
        if kind == "atlas-equilibria" and labels and label not in labels:
            _fail(f"plot --label {label}: not an equilibrium of this atlas; choose one of {', '.join(labels)}")
        plot_any(atlas, target, label=label)
        _done_plot(target, kind, as_json)
        return
    try:
        tr = load_trajectory(run_file)
    except (ValueError, KeyError) as exc:
        _fail(f"plot {run_file}: not a routhlab run file ({type(exc).__name__}: {exc})")
    if not len(tr.time):
        _fail(f"plot {run_file}: the run holds no saved state")
    fig, axes = plt.subplots(len(tr.coordinates) + 3, 1, figsize=(8, 2.0 * (len(tr.coordinates) + 3)), sharex=True)
    for i, c in enumerate(tr.coordinates):
        axes[i].plot(tr.time, tr.x[:, i])
        axes[i].set_ylabel(c)
    axes[-3].plot(tr.time, tr.nu_dot)
    axes[-3].set_ylabel("ν̇")
    # errors over their scales; with E₀ = 0 or p = 0 (a parabolic orbit, a radial fall) the absolute error
    # (a division by zero drew nan and inf)
    es = float(tr.attrs.get("energy_scale", 0.0)) or abs(float(tr.energy[0]))
    ps = abs(float(tr.momentum[0]))
    axes[-2].semilogy(tr.time, abs(tr.energy - tr.energy[0]) / (es or 1.0) + 1e-18)
    axes[-2].set_ylabel("|ΔE|/scale" if es else "|ΔE|")
    axes[-1].plot(tr.time, (tr.momentum - tr.momentum[0]) / (ps or 1.0))
    axes[-1].set_ylabel("Δp/p" if ps else "Δp")
    axes[-1].set_xlabel("time")
    fig.suptitle(f"{tr.method}, dt={tr.dt:g}: {tr.status}")
    fig.tight_layout()
    from .analysis.plots import save_png
    save_png(fig, target)
    _done_plot(target, "trajectory", as_json)


def _done_plot(target, kind, as_json):
    if as_json:
        _emit({"wrote": target, "kind": kind})
    else:
        _console().print(f"wrote {target}")


@app.command(context_settings=_EXTRA)
def sweep(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
          param: list[str] = typer.Option(..., "--param", help="NAME=START:STOP:COUNT[:log] (repeat for a grid)"),
          task: str = typer.Option("equilibria", "--task", help="equilibria | ensemble"),
          out: Path = typer.Option(..., "--out", help="the atlas: OUT.nc (netCDF-4; blocks go to OUT.nc.chunks/ "
                                   "and are merged) or OUT.zarr (a Zarr store, each block written in place)"),
          radius: float = typer.Option(None, "--radius", help="orbit radius (unless swept; default 1)"),
          momentum: float = typer.Option(None, "--momentum", help="momentum instead of a radius"),
          scheduler: str = typer.Option(None, "--scheduler", help="tcp://HOST:PORT of a Dask cluster, or 'serial'"),
          workers: int = typer.Option(None, "--workers", min=1, help="LocalCluster worker processes (default: cores)"),
          chunk_size: int = typer.Option(None, "--chunk-size", help="grid points per chunk"),
          resume: bool = typer.Option(False, "--resume", help="skip the chunks already written"),
          mode: str = typer.Option("continuation", "--mode", help="equilibria: continuation | full"),
          equilibrium: str = typer.Option(DEFAULT_EQUILIBRIUM, "--equilibrium", help="ensemble: the equilibrium perturbed"),
          members: int = typer.Option(64, "--members", min=1, help="ensemble: perturbations per grid point"),
          orbits: float = typer.Option(100, "--orbits", min=0.0, help="ensemble: orbits integrated"),
          amplitude: float = typer.Option(1e-3, "--amplitude", help="ensemble: perturbation size (scaled)"),
          method: str = typer.Option("midpoint", "--method", help="ensemble: integrator"),
          seed: int = typer.Option(0, "--seed", help="ensemble: random seed"),
        as_json: bool = _json_option()):
    """A parameter sweep on Dask: stability atlas (equilibria) or Monte-Carlo ensembles.

    Example: routhlab sweep hinged-pair --param hinge_mass=0.01:0.1:8 --param length=0.004:0.006:4 --out atlas.nc
    """
    _json_mode("sweep", as_json)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from .analysis import SweepError, sweep as run_sweep
    from .extras import MissingExtraError

    m = _model(ctx, model)
    if out.suffix == ".zarr":       # a store is a folder: only where it goes must be writable
        if out.exists() and not out.is_dir():
            _fail(f"--out {out}: a file, not a Zarr store (a folder); give another name")
        _check_out("--out", out.parent / "x")
    else:
        _check_out("--out", out, resume, replaces={"atlas-equilibria", "atlas-ensemble"}, what="an atlas")
        if resume and out.exists():     # --resume continues an atlas; it never replaces another file
            from .ncfile import kind as file_kind
            try:
                what = file_kind(out) or "no routhlab kind"
            except Exception:
                what = "not a netCDF file"
            if not what.startswith("atlas"):
                _fail(f"--resume: {out} is not a routhlab atlas ({what}); give the atlas to resume, or another "
                      "--out")
    if radius is not None and momentum is not None:
        _fail("give at most one of --radius and --momentum")
    if task not in ("equilibria", "ensemble"):
        _fail(f"--task {task!r}: choose equilibria or ensemble")
    if mode not in ("continuation", "full"):
        _fail(f"--mode {mode!r}: choose continuation or full")
    opts = {"mode": mode} if task == "equilibria" else {
        "equilibrium": equilibrium, "members": members, "orbits": orbits, "amplitude": amplitude, "method": method,
        "seed": seed}
    if momentum is not None:
        opts["momentum"] = momentum
    else:
        opts["radius"] = 1.0 if radius is None else radius
    con = _console(stderr=True)
    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=con, transient=False) as prog:
        bar = prog.add_task(f"{task} sweep", total=None)

        def say(done, total):
            prog.update(bar, completed=done, total=total)
        try:
            ds = run_sweep(m, param, task, out, chunk_size=chunk_size, scheduler=scheduler, workers=workers,
                           resume=resume, progress=say, **opts)
        except (SweepError, ModelError, ValueError, MissingExtraError) as exc:
            _fail(str(exc))
    import math
    npts = math.prod(len(ds[n]) for n, _ in json.loads(ds.attrs["sweep"])["params"])
    from rich.markup import escape
    status = [str(v) for v in ds["status"].values.ravel()] if "status" in ds else []
    bad = [v for v in status if v != "ok"]
    if status and len(bad) == len(status):     # the atlas is kept: it records each point's reason
        _fail(f"every one of the {npts} grid points failed (each reason is in the atlas's `status`, {out}); the "
              f"first: {bad[0]}", code=1)
    if bad:
        con.print(f"[yellow]warning:[/] {len(bad)} of {npts} grid points failed (their reasons are in `status`); "
                  f"the first: {escape(bad[0])}", highlight=False)
    if as_json:
        _emit({"out": out, "task": task, "points": npts, "params": {n: ds[n].values for n, _ in
                                                                     json.loads(ds.attrs["sweep"])["params"]},
               "chunks": int(ds.attrs["chunks"]), "chunks_run": int(ds.attrs["chunks_run"]),
               "wall_s": float(ds.attrs["wall_s"])})
        return
    _console().print(f"wrote {out}: {npts} grid points, {ds.attrs['chunks_run']} of {ds.attrs['chunks']} "
                    f"chunks run in {ds.attrs['wall_s']:.1f} s", highlight=False)


@app.command()
def reproduce(paper: str = typer.Argument(..., help="the paper: sanyal2004"),
              out: Path = typer.Option(..., "--out", help="directory for report.md, report.html and data/"),
              quick: bool = typer.Option(False, "--quick", help="shorter simulations (same tables)"),
        as_json: bool = _json_option()):
    """Re-derive the paper's results with routhlab, side by side with what it printed.

    Example: routhlab reproduce sanyal2004 --out results/ --quick
    """
    _json_mode("reproduce", as_json)
    import time

    if paper != "sanyal2004":
        _fail(f"reproduce: unknown paper {paper!r}; available: sanyal2004")
    from .report import reproduce as run

    con = _console(stderr=True)
    t0 = time.perf_counter()
    from .extras import MissingExtraError
    try:
        with _stages(con, "reproducing") as say:
            res = run(out, quick=quick, progress=say)
    except MissingExtraError as exc:
        _fail(str(exc))
    bad = [e for e in res["errata"] if not e["agrees"]]
    if as_json:
        _emit({"out": out, "quick": quick, "seconds": time.perf_counter() - t0,
               "files": sorted(str(p.relative_to(out)) for p in Path(out).rglob("*") if p.is_file()),
               "statements_checked": len(res["errata"]), "paper_wrong": len(bad), "errata": res["errata"]})
        return
    _console().print(f"wrote {out}/report.html, {out}/report.md and {out}/data/ in {time.perf_counter() - t0:.0f} s; "
                    f"{len(res['errata'])} statements checked, {len(bad)} where the paper is wrong", highlight=False)


@app.command(context_settings=_EXTRA)
def analyze(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
            out: Path = typer.Option(..., "--out", help="directory for report.md, analysis.json and figures"),
            radius: float = typer.Option(1.0, "--radius", help="orbit radius of the base point"),
            orbits: float = typer.Option(2.0, "--orbits", min=0.0, help="length of each simulation near a stable equilibrium"),
        as_json: bool = _json_option()):
    """The paper's study for any model: equilibria, verdicts, simulations near the stable ones.

    Example: routhlab analyze examples/three_link_chain.toml --out chain-study/
    """
    _json_mode("analyze", as_json)
    from .equilibria import EquilibriumError
    from .extras import MissingExtraError
    from .report import analyze as run

    m = _model(ctx, model)
    if out.exists() and not out.is_dir():
        _fail(f"--out {out}: a file, not a folder; analyze writes a folder (report.md, analysis.json, figures): "
              "give another name")
    _check_out("--out", out / "report.md")
    _compile_notice(m)
    con = _console(stderr=True)
    try:
        with _stages(con, "analysing") as say:
            doc = run(m, out, radius=radius, orbits=orbits, progress=say)
    except (EquilibriumError, ModelError, ValueError, MissingExtraError) as exc:
        _fail(str(exc))
    if as_json:
        _emit({"out": out, **doc})
        return
    _console().print(f"wrote {out}/report.md and {out}/analysis.json: {len(doc['equilibria'])} equilibria, "
                    f"{len(doc['simulations'])} simulations", highlight=False)


control_app = typer.Typer(no_args_is_help=True, help="control by the model's actuated hinges and wheels: "
                                                      "controllability, LQR, optimal manoeuvres (DMOC)")
app.add_typer(control_app, name="control")


def _control_equilibrium(m, radius, momentum, equilibrium, at, index):
    """The equilibrium of --radius/--momentum, --equilibrium, --at or --index."""
    from .equilibria import EquilibriumError, relative_equilibria
    if (radius is None) == (momentum is None):
        _fail("give exactly one of --radius R or --momentum P")
    if at is not None and index is not None:        # before the equilibria are computed
        _fail("give --at (a point of a family) or --index (a listed equilibrium), not both")
    try:
        eqs = relative_equilibria(m, radius=radius, momentum=momentum)
    except (EquilibriumError, ModelError, ValueError) as exc:
        _fail(str(exc))
    if at is None:
        return _pick(eqs, equilibrium, index)
    fam = [f for f in eqs.families if f.label == equilibrium]
    if not fam:
        _fail(f"--at: {equilibrium!r} is not a family here; families: {sorted(f.label for f in eqs.families)}")
    key, _, val = at.partition("=")
    try:
        return fam[0].at(**{key.strip(): float(_parse_value(val, None))})
    except (ValueError, UsageError) as exc:
        _fail(f"--at {at!r}: {exc}")


def _inputs(text: str):
    try:
        names = _split(text)
    except UsageError as exc:
        _fail(f"--inputs: {exc}")
    return "hinges" if names == ["hinges"] else names


def _pairs(option: str, text: str | None) -> dict:
    """NAME=VALUE[,NAME=VALUE…] (values may use pi)."""
    out = {}
    try:
        parts = _split(text) if text else []
    except UsageError as exc:
        _fail(f"{option}: {exc}")
    for part in parts:
        key, eq, val = part.partition("=")
        if not eq or not key.strip():
            _fail(f"{option} {text!r}: expected NAME=VALUE (comma-separated), e.g. {option} hinge=1e-3")
        try:
            out[key.strip()] = _number(val.strip())
        except (ValueError, SyntaxError, UsageError):
            _fail(f"{option} {text!r}: {val.strip()!r} is not a number")
    return out


@control_app.command("transfer", context_settings=_EXTRA)
def control_transfer(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
                     radius: float = typer.Option(None, "--radius", help="orbit radius of the start (base point)"),
                     momentum: float = typer.Option(None, "--momentum", help="conserved momentum p"),
                     equilibrium: str = typer.Option(..., "--equilibrium", help="the start: a family label (x2, …)"),
                     at: str = typer.Option(None, "--at", help="a member of a family: COORDINATE=VALUE"),
                     index: int = typer.Option(None, "--index", help="which member when the label has several (default 0)"),
                     target: str = typer.Option(..., "--target",
                                                help="energy=ΔE (orbital energy of the centre of mass), radius=R1 "
                                                     "(a circular orbit; needs a wheel) or apse=Δϖ (turn the apse "
                                                     "line, rad; needs --eccentricity)"),
                     eccentricity: float = typer.Option(0.0, "--eccentricity",
                                                        help="start at periapsis of an orbit of this eccentricity "
                                                             "(the equilibrium's configuration at rest; default 0: "
                                                             "the equilibrium itself)"),
                     orbits: float = typer.Option(..., "--orbits", help="duration, in orbits of the start"),
                     inputs: str = typer.Option("hinges", "--inputs", help="actuated hinges/wheels, comma-separated"),
                     bound: str = typer.Option(None, "--bound", help="torque bounds NAME=VALUE, comma-separated"),
                     nodes: int = typer.Option(None, "--nodes", help="steps of the program, inputs held on each "
                                                                      "(default: |s|·Δt = 0.5 for the fastest mode)"),
                     method: str = typer.Option("gauss8", "--method", help="midpoint | gauss4 | gauss6 | gauss8"),
                     reference: bool = typer.Option(True, "--reference/--no-reference",
                                                    help="replay also with DOP853 on the unreduced equations"),
                     out: Path = typer.Option(None, "--out", help="the plan as netCDF (for simulate --control)"),
                     as_json: bool = _json_option()):
    """The minimum-∫|u|² manoeuvre to a target orbit by shape and attitude change (DMOC on IPOPT),
    replayed by the forced simulation. Exit 1 when IPOPT does not converge (its status named).

    Example: routhlab control transfer dumbbell --wheel 0.01 --radius 1 --equilibrium F1
    --target radius=1.0002 --orbits 4 --inputs wheel --out plan.nc

    Turning the apse of an eccentric orbit: routhlab control transfer hinged-pair --length 0.05
    --hinge-mass 0.1 --hinge-stiffness 0.01 --hinge-rest-angle 2.0944 --radius 1 --equilibrium E3
    --eccentricity 0.05 --target apse=0.17 --orbits 2 --inputs hinge
    """
    _json_mode("control transfer", as_json)
    import warnings

    from .control import ControlError, transfer

    m = _model(ctx, model)
    if out is not None:     # before the solve (an --out under a file failed after it, the plan lost)
        _check_out("--out", out, replaces={"plan"}, what="a plan")
    tgt = _pairs("--target", target)
    e = _control_equilibrium(m, radius, momentum, equilibrium, at, index)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            plan = transfer(m, e, tgt, orbits=orbits, inputs=_inputs(inputs), bounds=_pairs("--bound", bound),
                            nodes=nodes, method=method, eccentricity=eccentricity)
            rep = plan.replay()
            ref = plan.replay("reference") if reference else None
    except (ControlError, ImportError) as exc:
        _fail(str(exc))
    if out is not None:
        plan.to_netcdf(out)
    doc = {"converged": plan.converged, "status": plan.status, "cost": plan.cost, "target": plan.target,
           "planned": plan.planned, "achieved": rep.achieved, "max_input": plan.max_input,
           "momentum_error": rep.momentum_error, "deviation_from_plan": rep.deviation,
           "iterations": plan.iterations, "solve_seconds": plan.solve_seconds, "nodes": len(plan.u),
           "dt": plan.dt, "method": plan.method, "inputs": list(plan.inputs), "x0": plan.x0.tolist(),
           "momentum": plan.momentum, "duration": plan.duration,
           "reference": ref.to_data() if ref is not None else None, "out": str(out) if out else None}
    if as_json:
        _emit(doc)
    else:
        con = _console()
        key = next(iter(plan.target))
        con.print(f"[bold]{m.name}[/] from {equilibrium}: {key} target {plan.target[key]:+.6g} in {orbits:g} orbits, "
                  f"inputs {', '.join(plan.inputs)}; IPOPT {plan.status} after {plan.iterations} iterations "
                  f"({plan.solve_seconds:.1f} s)", highlight=False)
        con.print(f"cost ∫|u|² dt = {plan.cost:.6e}; max |u| " +
                  ", ".join(f"{k} {v:.4e}" for k, v in plan.max_input.items()), highlight=False)
        if plan.planned.get("free_apse_change") is not None:
            con.print(f"the free motion alone turns the apse by {plan.planned['free_apse_change']:+.6g} rad in the same "
                      f"time (the body's quadrupole)", highlight=False)
        con.print(f"replay ({rep.method}): {key} {rep.achieved.get(key, float('nan')):+.12g}, deviation from the plan "
                  f"{rep.deviation:.2e}, |Δp|/|p| {rep.momentum_error:.1e}", highlight=False)
        if ref is not None:
            con.print(f"replay (reference, DOP853): {key} {ref.achieved.get(key, float('nan')):+.12g}, deviation "
                      f"{ref.deviation:.2e}, |Δp|/|p| {ref.momentum_error:.1e}", highlight=False)
        if out is not None:
            con.print(f"wrote {out}; run it with: routhlab simulate {model} … --x0 "
                      f"{','.join(repr(float(v)) for v in plan.x0)} --xdot0 {','.join(['0'] * m.n)} --momentum "
                      f"{plan.momentum!r} --t-end {plan.duration!r} --dt {plan.dt!r} --method {plan.method} "
                      f"--control {out} --out run.nc", highlight=False)
    if not plan.converged:
        _console(stderr=True).print(f"[bold red]not converged[/]: IPOPT {plan.status}; the plan is not a solution",
                                   highlight=False)
        raise typer.Exit(1)
    for r_ in (rep, ref):
        if r_ is not None and not r_.trajectory.ok:
            _console(stderr=True).print(f"[bold red]replay failed[/] ({r_.method}): {r_.trajectory.status}: "
                                       f"{r_.trajectory.message}", highlight=False)
            raise typer.Exit(1)


@control_app.command("lqr", context_settings=_EXTRA)
def control_lqr(ctx: typer.Context, model: str = typer.Argument(..., help="builder name with options, or a TOML file"),
                radius: float = typer.Option(None, "--radius", help="orbit radius of the base point"),
                momentum: float = typer.Option(None, "--momentum", help="conserved momentum p"),
                equilibrium: str = typer.Option(..., "--equilibrium", help="family label (x1…x5 for the hinged pair)"),
                at: str = typer.Option(None, "--at", help="a member of a family: COORDINATE=VALUE (e.g. alpha=0.5236)"),
                index: int = typer.Option(None, "--index", help="which member when the label has several (default 0)"),
                inputs: str = typer.Option("hinges", "--inputs", help="actuated hinges, comma-separated (default: all)"),
                as_json: bool = _json_option()):
    """Controllability (mode by mode) and the LQR feedback at one relative equilibrium.

    Example: routhlab control lqr hinged-pair --metric paper --radius 1 --equilibrium x4 --at alpha=pi/6
    """
    _json_mode("control lqr", as_json)
    from .control import ControlError, controllability, lqr

    m = _model(ctx, model)
    e = _control_equilibrium(m, radius, momentum, equilibrium, at, index)
    names = _inputs(inputs)
    try:
        ctl = lqr(m, e, names)
    except ControlError as exc:
        try:
            ctl = controllability(m, e, names)
        except ControlError:
            _fail(str(exc))
        if as_json:
            _emit({**ctl.to_data(), "gain": None}, error=str(exc))
        else:
            _console().print(f"[bold red]no stabilising feedback[/]: {exc}", highlight=False)
        raise typer.Exit(1)
    if as_json:
        _emit(ctl.to_data())
        return
    con = _console()
    con.print(f"[bold]{m.name}[/] {equilibrium} at x = ({', '.join(f'{v:.8g}' for v in e.x)}), p = {e.momentum:.10g}; "
              f"inputs {', '.join(ctl.inputs)}: {'controllable' if ctl.controllable else 'not controllable'} "
              f"(Kalman rank {ctl.kalman_rank} of {ctl.A.shape[0]})", highlight=False)
    t = Table("open-loop s", "multiplicity", "PBH index", "not reached", *[f"index ({n})" for n in ctl.inputs])
    for md in ctl.modes:
        t.add_row(_spec(md.eigenvalue), str(md.multiplicity), f"{md.index:.2e}", str(md.uncontrollable),
                  *[f"{md.reach[n]:.2e}" for n in ctl.inputs])
    con.print(_fold(t))
    con.print("closed loop: " + ", ".join(_spec(s) for s in sorted(ctl.closed_loop_spectrum, key=lambda s: s.real)),
              highlight=False)
    con.print("gain (u = −K·(x − x_e, ẋ)): " + "; ".join(", ".join(f"{v:.4g}" for v in row) for row in ctl.gain),
              highlight=False)


def main() -> None:
    if "--json" not in sys.argv[1:]:
        app()
        return
    try:        # typer ≥ 0.17 vendors click
        from typer._click import exceptions as cx
    except ImportError:         # pragma: no cover - older typer on PyPI's click
        from click import exceptions as cx
    try:        # --json: a usage error (a missing option) is an envelope on stdout too
        rc = app(standalone_mode=False)     # a command's typer.Exit(code) comes back as its code
    except (cx.ClickException, typer.Abort) as exc:  # a usage error, another click error, Ctrl-C at a prompt
        words = [w for w in sys.argv[1:] if not w.startswith("-")]
        _JSON["command"] = " ".join(words[:2]) if words[:1] == ["control"] else (words[0] if words else "")
        if isinstance(exc, cx.ClickException):
            exc.show()
            message, code = exc.format_message(), exc.exit_code
        else:
            message, code = "aborted", 1
            print("Aborted!", file=sys.stderr)
        _emit(None, error=message)
        raise SystemExit(code) from None
    raise SystemExit(rc if isinstance(rc, int) else 0)


if __name__ == "__main__":
    main()
