"""The paper's discrete Routh step generated as straight-line scalar code for one model.

The generic step (``integrators/kernels/``) works on small heap arrays: the compiler cannot keep
them in registers (possible aliasing) nor fold the structural zeros of ∂M through the Schur
complement, and a C compiler given stack arrays can. Here the whole step — M, ∂M, ∇V (CSE'd),
h, ∂h, A, ∂A, ∇V_p (with 1/g_νν as a placeholder symbol, so zeros fold and the reciprocal is
shared), the Newton iteration with its Jacobian and an unrolled elimination, the Cholesky test
of h and the update — is emitted as scalar assignments, once in Python (Numba) and once in C
from the same statement list, so that ``bench/bench_c_step.py`` compares the same code.

Same algorithm and convergence test as the generic step; the elimination has no pivoting
(J = h − dt(…) with h positive definite): a pivot below 1e-13 of its row falls back to the
generic pivoted solve.
"""

from __future__ import annotations

#: the straight-line step kernels are compiled as functions of their own and called, not inlined
#: by Numba: an ``inline='always'`` kernel is typed and lowered again inside each caller (the loop
#: of the scheme, unforced and forced, and any direct call). Measured on the N = 3 hinged pair:
#: ``advance_midpoint`` took 16 s to compile with the kernel inlined, 2.6 s calling it, the kernel
#: itself 10 s once for every caller; the call costs the step 0–30 ns (368 → 383 ns discrete
#: Routh). They allocate nothing, so they run without reference counting, as the stepping
#: functions do (codegen.NO_NRT).
SCALAR_DECORATOR = "cache=True, nogil=True, _nrt=False"
#: the point terms stay inlined into gauss's residual (called once per stage and Newton pass, as a call they
#: cost gauss8 on the 3-link chain 21.3 µs a step instead of 13.6, measured)
POINT_TERMS_DECORATOR = "cache=True, nogil=True, inline='always'"


def _sym(name):
    import sympy as sp
    return sp.Symbol(name, real=True)


def _first_order_block(S):
    """CSE targets for M (upper triangle), ∂M and ∇V with placeholder symbols for each
    (structural zeros are sp.Integer(0) and get no target)."""
    import sympy as sp

    nq = len(S.x) + 1
    M = S.M
    tg, ex, Ms, dMs, dVs = [], [], {}, {}, []
    for i in range(nq):
        for j in range(i, nq):
            e = M[i, j]
            Ms[(i, j)] = Ms[(j, i)] = sp.Integer(0) if e == 0 else _sym(f"M_{i}_{j}")
            if e != 0:
                tg.append(f"M_{i}_{j}")
                ex.append(e)
    for k, s in enumerate(S.x):
        for i in range(nq):
            for j in range(i, nq):
                e = sp.diff(M[i, j], s)
                dMs[(k, i, j)] = dMs[(k, j, i)] = sp.Integer(0) if e == 0 else _sym(f"dM_{k}_{i}_{j}")
                if e != 0:
                    tg.append(f"dM_{k}_{i}_{j}")
                    ex.append(e)
    for k, s in enumerate(S.x):
        tg.append(f"dV_{k}")
        ex.append(sp.diff(S.V, s))
        dVs.append(_sym(f"dV_{k}"))
    return tg, ex, Ms, dMs, dVs


def _schur_terms(n, Ms, dMs, dVs, let):
    """A, ∇V_p, ∂A, h, ∂h from the placeholders (as the generic schur_terms, with ig = 1/g_νν,
    ig2 = ig², cpp = p²/2); ``let(name, expr)`` emits an assignment and returns its symbol."""
    XQ = [0] + list(range(2, n + 1))
    ig, ig2, c = _sym("ig"), _sym("ig2"), _sym("cpp")
    A, g, dA, h, dh = {}, {}, {}, {}, {}
    for i in range(n):
        qi = XQ[i]
        ai = Ms[(qi, 1)]
        A[i] = let(f"A_{i}", ai * ig)
        g[i] = let(f"g_{i}", dVs[i] - c * dMs[(i, 1, 1)] * ig2)
        for k in range(n):
            dA[(i, k)] = let(f"dA_{i}_{k}", dMs[(k, qi, 1)] * ig - ai * dMs[(k, 1, 1)] * ig2)
    for i in range(n):
        qi = XQ[i]
        ai = Ms[(qi, 1)]
        for j in range(i, n):
            qj = XQ[j]
            aj = Ms[(qj, 1)]
            h[(i, j)] = h[(j, i)] = let(f"h_{i}_{j}", Ms[(qi, qj)] - ai * aj * ig)
            for k in range(n):
                dh[(k, i, j)] = dh[(k, j, i)] = let(
                    f"dh_{k}_{i}_{j}",
                    dMs[(k, qi, qj)] - (dMs[(k, qi, 1)] * aj + ai * dMs[(k, qj, 1)]) * ig + ai * aj * dMs[(k, 1, 1)] * ig2)
    return A, g, dA, h, dh


def _rx_parts(n, dA, dh, v, p, k):
    """The velocity terms of R_x,k = ½ v·∂_k h·v + p Σ_i ∂A[i, k] v_i − ∂_k V_p, from the
    Schur-term symbols: (p Σ_i ∂A[i, k] v_i, ½ v·∂_k h·v) (their sizes enter the residual scale)."""
    import sympy as sp
    return (sum(p * dA[(i, k)] * v[i] for i in range(n)),
            sum(sp.Rational(1, 2) * dh[(k, i, j)] * v[i] * v[j] for i in range(n) for j in range(n)))


def _scale_expr(n, i, y, h, A, v, p, cdt, dVs, dMs, ra, rb):
    """The residual scale of component i (integrators/kernels/newton.py): |y| + |pA| + Σ_j |h_ij v_j|
    + cdt (|∂V| + |p²∂g_νν/(2g_νν²)| + |p ∂A·v| + ½|v·∂h·v|)."""
    import sympy as sp
    return (sp.Abs(y) + sp.Abs(p * A[i]) + sum(sp.Abs(h[(i, j)] * v[j]) for j in range(n))
            + sp.Abs(cdt) * (sp.Abs(dVs[i]) + sp.Abs(_sym("cpp") * dMs[(i, 1, 1)] * _sym("ig2")) + sp.Abs(ra) + sp.Abs(rb)))


def _py_emitters(L, sub, py):
    """emit_cse(targets, exprs, level) and let(name, expr, level) appending Python lines to L
    (let skips a structural zero and returns the name's symbol)."""
    import sympy as sp
    ind = "    "

    def emit_cse(tg, ex, level):
        ex = [sp.sympify(e).xreplace(sub) for e in ex]
        reps, red = sp.cse(ex, symbols=sp.numbered_symbols("t_"), order="none")
        for s_, e in reps:
            L.append(f"{ind * level}{s_} = {py.doprint(e)}")
        for t, e in zip(tg, red):
            L.append(f"{ind * level}{t} = {py.doprint(e)}")

    def let(name, e, level):
        e = sp.sympify(e)
        if e == 0:
            return sp.Integer(0)
        L.append(f"{ind * level}{name} = {py.doprint(e.xreplace(sub))}")
        return _sym(name)
    return emit_cse, let


#: the force arguments of the forced straight-line kernels: one member's force data and work rows, as
#: ``integrators/kernels/forces.member`` hands them on (the kernels inline its ``force_inline`` at their point)
FORCE_ARGS = "kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv, tmp"


def _force_start(n, ind, t, xf):
    """Evaluate the force once, at time ``t``, point ``xf[i]`` (expressions) and the starting
    velocity v_i: q0_i, the exact derivatives qx_i_j, qv_i_j (integrators/kernels/forces.force), and
    v0_i. The kernels run only forces of the kinds ``forces.AFFINE`` (samples, linear feedback), affine
    in (x, v) at fixed t, so Q at the Newton iterates is q0 + ∂Q/∂x δx + ∂Q/∂v δv exactly: one call
    per step, inlined (:func:`force_inline`); evaluated in every iteration through a call it cost the
    discrete Routh step 1.6× its unforced step, now 1.2–1.3× (bench/bench_control.py)."""
    L = [f"{ind}xf[{i}] = {xf[i]}" for i in range(n)] + [f"{ind}vf[{i}] = v_{i}" for i in range(n)]
    L.append(f"{ind}force_inline(kind, T, U, K, D, ref, {t}, xf, vf, Q, Qx, Qv, tmp)")
    L += [f"{ind}q0_{i} = Q[{i}]" for i in range(n)] + [f"{ind}v0_{i} = v_{i}" for i in range(n)]
    L += [f"{ind}q{w}_{i}_{j} = Q{w}[{i}, {j}]" for w in "xv" for i in range(n) for j in range(n)]
    return L


def _force_at_iterate(n, ind, cx):
    """q_i = Q at the current v_i: q0 + (qv + cx·qx)(v − v0), the point moving by cx·δv."""
    L = [f"{ind}dv_{j} = v_{j} - v0_{j}" for j in range(n)]
    for i in range(n):
        terms = [f"(qv_{i}_{j} + {cx} * qx_{i}_{j}) * dv_{j}" if cx else f"qv_{i}_{j} * dv_{j}" for j in range(n)]
        L.append(f"{ind}q_{i} = q0_{i} + " + " + ".join(terms))
    return L


def statements(S, forced=False):
    """(kind, …) statements of the step for symbolic mechanics S (see module docstring); ``forced``:
    with the force Q(t, x₀, v) of the discrete Lagrange–d'Alembert principle (as the generic page
    integrators/kernels/discrete_routh.py: G −= Δt Q, the Jacobian −= Δt ∂Q/∂v)."""
    import sympy as sp

    n = len(S.x)
    XQ = [0] + list(range(2, n + 1))
    sym = _sym
    out = []
    # 1. M (upper triangle), dM, dV in one CSE
    tg, ex, Ms, dMs, dVs = _first_order_block(S)
    out.append(("cse", tg, ex))
    # 2. Schur terms with placeholders ig = 1/g_νν, ig2 = ig²
    p, dt = sym("p"), sym("dt")
    out.append(("let", "ig", 1 / Ms[(1, 1)]))
    out.append(("let", "ig2", sym("ig") * sym("ig")))
    out.append(("let", "cpp", p * p / 2))

    def let(name, e):
        if e == 0:
            return sp.Integer(0)
        out.append(("let", name, e))
        return sym(name)
    A, g, dA, h, dh = _schur_terms(n, Ms, dMs, dVs, let)
    # 3. Newton: residual G = h v + p A − dt R_x − y, R_x,k = ½ v·∂_k h·v + p Σ ∂A[i,k] v_i − g_k
    v = [sym(f"v_{i}") for i in range(n)]
    ys = [sym(f"y_{i}") for i in range(n)]
    loop_body, scale = [], []
    q = [sym(f"q_{i}") if forced else 0 for i in range(n)]
    for k in range(n):
        ra, rb = _rx_parts(n, dA, dh, v, p, k)
        loop_body += [("set", f"ra_{k}", ra), ("set", f"rb_{k}", rb),
                      ("set", f"rx_{k}", sym(f"ra_{k}") + sym(f"rb_{k}") - g[k])]
        scale.append(("set", f"sc_{k}", _scale_expr(n, k, ys[k], h, A, v, p, dt, dVs, dMs, sym(f"ra_{k}"),
                                                     sym(f"rb_{k}")) + sp.Abs(dt) * sp.Abs(q[k])))
    if forced:      # Q(t, x₀, v): the point as stored (not reduced), as kernels/forces.force_at
        out.append(("code", _force_start(n, "", "t", [f"x[{i}]" for i in range(n)])))
        loop_body.append(("code", _force_at_iterate(n, "", None)))
    for i in range(n):
        G = p * A[i] - dt * (sym(f"rx_{i}") + q[i]) - ys[i] + sum(h[(i, j)] * v[j] for j in range(n))
        loop_body.append(("set", f"G_{i}", G))
    out.append(("newton", loop_body, n, scale))
    jac = []
    for k in range(n):
        for j in range(n):
            cexpr = p * dA[(j, k)] + sum(dh[(k, j, l)] * v[l] for l in range(n))
            jac.append(("set", f"a_{k}_{j}", h[(k, j)] - dt * (cexpr + (sym(f"qv_{k}_{j}") if forced else 0))))
    out.append(("jacobian", jac))
    # 4. update
    upd = [("set", "nurate", (p - sum(Ms[(XQ[i], 1)] * v[i] for i in range(n))) * sym("ig"))]
    if forced:      # the force's work Δt Q·v
        upd.append(("set", "qv", sum(q[i] * v[i] for i in range(n))))
    for i in range(n):
        upd.append(("set", f"y_{i}", p * A[i] + sum(h[(i, j)] * v[j] for j in range(n))))
    out.append(("update", upd, [h[(i, j)] for i in range(n) for j in range(n)]))
    return out, n


def _periodic_lines(n, ind):
    """Angles in which the model is periodic enter the kernel reduced to [−2π, 2π] when they left
    it (as mechanics/kernels/reduced.periodic_reduce; the stored x keeps its full value)."""
    return [f"{ind}if PERIODIC[{i}] and abs(x_{i}) > 2.0 * math.pi:\n{ind * 2}x_{i} -= 2.0 * math.pi * np.round(x_{i} / (2.0 * math.pi))"
            for i in range(1, n)]


def _printers():
    from .printing import c_printer, python_printer
    return python_printer(), c_printer()


def python_source(S, slot_symbols, forced=False) -> str:
    """``step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work)`` for the generated module;
    ``forced``: ``step_discrete_routh_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, <FORCE_ARGS>)``,
    the same step with a force (acc += Δt Q·v, the force's work)."""
    return _emit(S, slot_symbols, "py", forced)


def c_source(S, slot_symbols) -> str:
    """The same step in C: ``static int step_s(double *x, double *y, double *nu, const double *P,
    double p, double dt, double tol, int maxit, double *v)``."""
    return _emit(S, slot_symbols, "c")


def _emit(S, slot_symbols, lang, forced=False) -> str:
    import sympy as sp

    stmts, n = statements(S, forced)
    py, cp = _printers()
    pr = py if lang == "py" else cp
    sub = {s: sp.Symbol(f"x_{i}", real=True) for i, s in enumerate(S.x)}
    sub.update({s: sp.Symbol(f"P_{k}", real=True) for k, s in enumerate(slot_symbols)})
    sub[S.p] = sp.Symbol("p", real=True)
    L = []
    ind = "    "

    def assign(name, e, new=True, level=1):
        text = pr.doprint(sp.sympify(e).xreplace(sub))
        if lang == "py":
            L.append(f"{ind * level}{name} = {text}")
        else:
            L.append(f"{ind * level}{'double ' if new else ''}{name} = {text};")
    if lang == "py":
        L.append(f"@njit({SCALAR_DECORATOR})")
        L.append(f"def step_discrete_routh_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, {FORCE_ARGS}):" if forced
                 else "def step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work):")
        L.append(f'{ind}"""The paper\'s discrete Routh step as scalar code (routhlab.mechanics.scalarstep)."""')
        L += [f"{ind}x_{i} = x[{i}]" for i in range(n)] + _periodic_lines(n, ind)
        L += [f"{ind}P_{k} = P[{k}]" for k in range(len(slot_symbols))]
        L += [f"{ind}v_{i} = work[{i}]" for i in range(n)]
        L += [f"{ind}y_{i} = y[{i}]" for i in range(n)]
    else:
        L.append("static int step_s(double *x, double *y, double *nu, const double *P, double p, double dt, "
                 "double tol, int maxit, double *v) {")
        L += [f"{ind}const double x_{i} = x[{i}];" for i in range(n)]
        L += [f"{ind}const double P_{k} = P[{k}];" for k in range(len(slot_symbols))]
        L += [f"{ind}double v_{i} = v[{i}];" for i in range(n)]
        L += [f"{ind}double y_{i} = y[{i}];" for i in range(n)]
    for st in stmts:
        kind = st[0]
        if kind == "cse":
            _, tg, ex = st
            ex = [sp.sympify(e).xreplace(sub) for e in ex]
            reps, red = sp.cse(ex, symbols=sp.numbered_symbols("t_"), order="none")
            for s_, e in reps:
                assign(str(s_), e)
            for t, e in zip(tg, red):
                assign(t, e)
        elif kind == "code":        # Python only (the forced kernels)
            L += [f"{ind}{line}" for line in st[1]]
        elif kind == "let":
            assign(st[1], st[2])
        elif kind == "newton":
            body = st[1]
            if lang == "py":
                L.append(f"{ind}res = np.inf")
                L.append(f"{ind}prev = np.inf")
                L.append(f"{ind}it = 0")
                L.append(f"{ind}conv = False")
                L.append(f"{ind}while it < maxit:")
                for st_ in body:
                    if st_[0] == "code":
                        L += [f"{ind * 2}{line}" for line in st_[1]]
                    else:
                        assign(st_[1], st_[2], level=2)
                L.append(f"{ind * 2}if it == 0:     # the residual scale, from the terms at the start")
                for _, name, e in st[3]:
                    assign(name, e, level=3)
                L.append(f"{ind * 2}res = max(" + ", ".join(f"abs(G_{i}) / max(sc_{i}, 1e-300)" for i in range(n))
                         + (", 0.0)" if n == 1 else ")"))
                # max drops a NaN that is not first: the sum of the G_i keeps it (a diverged iterate is
                # non-finite, never "converged" at 0; kernels/newton.py scaled_max)
                L.append(f"{ind * 2}if not np.isfinite(res + 0.0 * (" + " + ".join(f"G_{i}" for i in range(n)) + ")):")
                L.append(f"{ind * 3}return 3, it, res")
                L.append(f"{ind * 2}if converged(res, prev, tol):")
                L.append(f"{ind * 3}conv = True")
                L.append(f"{ind * 3}break")
                L.append(f"{ind * 2}prev = res")
            else:
                L.append(f"{ind}double res = INFINITY, prev = INFINITY;")
                L.append(f"{ind}int it = 0, converged = 0;")
                L += [f"{ind}double ra_{i}, rb_{i}, rx_{i}, G_{i}, sc_{i} = 0.0;" for i in range(n)]
                L.append(f"{ind}while (it < maxit) {{")
                for _, name, e in body:
                    assign(name, e, new=False, level=2)
                L.append(f"{ind * 2}if (it == 0) {{")
                for _, name, e in st[3]:
                    assign(name, e, new=False, level=3)
                L.append(f"{ind * 2}}}")
                L.append(f"{ind * 2}res = 0.0;")
                L += [f"{ind * 2}res = fmax(res, fabs(G_{i}) / fmax(sc_{i}, 1e-300));" for i in range(n)]
                L.append(f"{ind * 2}if (!isfinite(res + 0.0 * (" + " + ".join(f"G_{i}" for i in range(n)) + "))) return 3;")
                L.append(f"{ind * 2}if (res <= 0.25 * tol || (res <= 1e3 * tol && res >= 0.9 * prev) "
                         "|| (res <= tol && res <= 1e-4 * prev)) { converged = 1; break; }")
                L.append(f"{ind * 2}prev = res;")
        elif kind == "jacobian":
            for _, name, e in st[1]:
                assign(name, e, new=(lang == "c"), level=2)
            # unrolled elimination without pivoting on a_k_j, right-hand side G_k
            lv = 2
            for cc in range(n):
                row = ", ".join(f"abs(a_{cc}_{j})" for j in range(cc, n))
                if lang == "py":
                    L.append(f"{ind * lv}if not (abs(a_{cc}_{cc}) > 1e-13 * max(" + row + ", 0.0)):")
                    L.append(f"{ind * (lv + 1)}return -1, it, res    # a small pivot: the generic, pivoted step decides")
                else:
                    L.append(f"{ind * lv}{'double ' if cc == 0 else ''}rmax = 0.0;")
                    L += [f"{ind * lv}rmax = fmax(rmax, fabs(a_{cc}_{j}));" for j in range(cc, n)]
                    L.append(f"{ind * lv}if (!(fabs(a_{cc}_{cc}) > 1e-13 * rmax)) return 1;")
                for i in range(cc + 1, n):
                    f = f"f_{i}_{cc}"
                    if lang == "py":
                        L.append(f"{ind * lv}{f} = a_{i}_{cc} / a_{cc}_{cc}")
                        for j in range(cc + 1, n):
                            L.append(f"{ind * lv}a_{i}_{j} -= {f} * a_{cc}_{j}")
                        L.append(f"{ind * lv}G_{i} -= {f} * G_{cc}")
                    else:
                        L.append(f"{ind * lv}double {f} = a_{i}_{cc} / a_{cc}_{cc};")
                        for j in range(cc + 1, n):
                            L.append(f"{ind * lv}a_{i}_{j} -= {f} * a_{cc}_{j};")
                        L.append(f"{ind * lv}G_{i} -= {f} * G_{cc};")
            for i in range(n - 1, -1, -1):
                terms = " - ".join([f"G_{i}"] + [f"a_{i}_{j} * d_{j}" for j in range(i + 1, n)])
                if lang == "py":
                    L.append(f"{ind * lv}d_{i} = ({terms}) / a_{i}_{i}")
                else:
                    L.append(f"{ind * lv}double d_{i} = ({terms}) / a_{i}_{i};")
            for i in range(n):
                L.append(f"{ind * lv}v_{i} -= d_{i}" + (";" if lang == "c" else ""))
            L.append(f"{ind * lv}it += 1" + (";" if lang == "c" else ""))
            if lang == "c":
                L.append(f"{ind}}}")
            if lang == "py":
                L.append(f"{ind}if not conv:")
                L.append(f"{ind * 2}return 1, maxit, res")
            else:
                L.append(f"{ind}if (!converged) return 1;")
        elif kind == "update":
            upd, hs = st[1], st[2]
            # Cholesky test of h (as _spd: pivots above 1e-10 of their diagonal entries)
            H = [[hs[i * n + j] for j in range(n)] for i in range(n)]
            for j in range(n):
                s = " - ".join([pr.doprint(sp.sympify(H[j][j]).xreplace(sub))] + [f"l_{j}_{k} * l_{j}_{k}" for k in range(j)])
                hjj = pr.doprint(sp.sympify(H[j][j]).xreplace(sub))
                if lang == "py":
                    L.append(f"{ind}s_ = {s}")
                    L.append(f"{ind}if not (s_ > 1e-10 * abs({hjj})):")
                    L.append(f"{ind * 2}return 2, it, res")
                    L.append(f"{ind}l_{j}_{j} = math.sqrt(s_)")
                else:
                    L.append(f"{ind}{'double ' if j == 0 else ''}s_ = {s};")
                    L.append(f"{ind}if (!(s_ > 1e-10 * fabs({hjj}))) return 2;")
                    L.append(f"{ind}double l_{j}_{j} = sqrt(s_);")
                for i in range(j + 1, n):
                    si = " - ".join([pr.doprint(sp.sympify(H[i][j]).xreplace(sub))] + [f"l_{i}_{k} * l_{j}_{k}" for k in range(j)])
                    if lang == "py":
                        L.append(f"{ind}l_{i}_{j} = ({si}) / l_{j}_{j}")
                    else:
                        L.append(f"{ind}double l_{i}_{j} = ({si}) / l_{j}_{j};")
            for _, name, e in upd:
                assign(name, e, new=(lang == "c" and name == "nurate"))
            if lang == "py":
                L.append(f"{ind}nu[0] += dt * nurate")
                if forced:
                    L.append(f"{ind}acc[0] += dt * qv")
                for i in range(n):
                    L.append(f"{ind}y[{i}] = y_{i}")
                    L.append(f"{ind}x[{i}] = x[{i}] + dt * v_{i}")
                    L.append(f"{ind}work[{i}] = v_{i}")
                L.append(f"{ind}return 0, it, res")
            else:
                L.append(f"{ind}nu[0] += dt * nurate;")
                for i in range(n):
                    L.append(f"{ind}y[{i}] = y_{i};")
                    L.append(f"{ind}x[{i}] = x_{i} + dt * v_{i};")
                    L.append(f"{ind}v[{i}] = v_{i};")
                L.append(f"{ind}return 0;")
                L.append("}")
    return "\n".join(L) + "\n"


def _scalar_kernel_head(S, slot_symbols, pos, name, args, doc, decorator=SCALAR_DECORATOR):
    """The common start of a generated scalar kernel: the substitution of the model's symbols
    (coordinates → ``pos``_i, parameters → P_k, p), and the decorated signature."""
    sub = {s: _sym(f"{pos}_{i}") for i, s in enumerate(S.x)}
    sub.update({s: _sym(f"P_{k}") for k, s in enumerate(slot_symbols)})
    sub[S.p] = _sym("p")
    return sub, [f"@njit({decorator})", f"def {name}({args}):", f'    """{doc}"""']


def midpoint_python_source(S, slot_symbols, forced=False) -> str:
    """``step_midpoint_s(x, y, nu, P, p, dt, tol, maxit, work)``: the variational midpoint step of
    the Routhian (as integrators/kernels/midpoint.py, unforced) in straight-line scalar code;
    ``forced``: ``step_midpoint_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, <FORCE_ARGS>)`` with
    the force Q(t + Δt/2, x₀ + Δt/2 v, v) as the page has it (acc += Δt Q·v)."""
    import sympy as sp

    n = len(S.x)
    nq = n + 1
    XQ = [0] + list(range(2, nq))
    M = S.M
    sym = _sym
    py, _ = _printers()
    sub, L = _scalar_kernel_head(
        S, slot_symbols, "m", "step_midpoint_fs" if forced else "step_midpoint_s",
        f"x, y, nu, acc, t, P, p, dt, tol, maxit, work, {FORCE_ARGS}" if forced else "x, y, nu, P, p, dt, tol, maxit, work",
        "The variational midpoint step as scalar code (routhlab.mechanics.scalarstep)" + (", forced." if forced else "."))
    ind = "    "
    L += [f"{ind}x_{i} = x[{i}]" for i in range(n)] + _periodic_lines(n, ind)
    L += [f"{ind}y_{i} = y[{i}]" for i in range(n)]
    L += [f"{ind}v_{i} = work[{i}]" for i in range(n)]
    L += [f"{ind}P_{k} = P[{k}]" for k in range(len(slot_symbols))]
    if forced:
        L += _force_start(n, ind, "t + 0.5 * dt", [f"x[{i}] + 0.5 * dt * v_{i}" for i in range(n)])
    L += [f"{ind}cpp = 0.5 * p * p", f"{ind}res = np.inf", f"{ind}prev = np.inf", f"{ind}it = 0",
          f"{ind}conv = False", f"{ind}while it < maxit:"]
    lv = 2

    emit_cse, let = _py_emitters(L, sub, py)
    L += [f"{ind * lv}m_{i} = x_{i} + 0.5 * dt * v_{i}" for i in range(n)]
    # M, dM, dV at the midpoint, then the Schur terms
    tg, ex, Ms, dMs, dVs = _first_order_block(S)
    emit_cse(tg, ex, lv)
    ig, ig2, ig3, c, p, dt = sym("ig"), sym("ig2"), sym("ig3"), sym("cpp"), sym("p"), sym("dt")
    L.append(f"{ind * lv}ig = 1.0 / M_1_1")
    L.append(f"{ind * lv}ig2 = ig * ig")
    A, g, dA, h, dh = _schur_terms(n, Ms, dMs, dVs, lambda name, e: let(name, e, lv))
    v = [sym(f"v_{i}") for i in range(n)]
    ys = [sym(f"y_{i}") for i in range(n)]
    for k in range(n):
        ra, rb = _rx_parts(n, dA, dh, v, p, k)
        L.append(f"{ind * lv}ra_{k} = {py.doprint(sp.sympify(ra))}")
        L.append(f"{ind * lv}rb_{k} = {py.doprint(sp.sympify(rb))}")
        L.append(f"{ind * lv}rx_{k} = {py.doprint(sp.sympify(sym(f'ra_{k}') + sym(f'rb_{k}') - g[k]))}")
    q = [sym(f"q_{i}") if forced else 0 for i in range(n)]
    if forced:      # at the midpoint of the angles as stored (not reduced), as kernels/forces.force_at
        L += _force_at_iterate(n, ind * lv, "0.5 * dt")
        for i in range(n):
            L.append(f"{ind * lv}rx_{i} += q_{i}")      # R_x + Q: in G and in the update of y
    for i in range(n):
        G = p * A[i] - dt / 2 * sym(f"rx_{i}") - ys[i] + sum(h[(i, j)] * v[j] for j in range(n))
        L.append(f"{ind * lv}G_{i} = {py.doprint(sp.sympify(G))}")
    L.append(f"{ind * lv}if it == 0:     # the residual scale, from the terms at the start")
    for i in range(n):
        sc = _scale_expr(n, i, ys[i], h, A, v, p, dt / 2, dVs, dMs, sym(f"ra_{i}"), sym(f"rb_{i}")) \
            + sp.Abs(dt / 2) * sp.Abs(q[i])
        L.append(f"{ind * (lv + 1)}sc_{i} = {py.doprint(sp.sympify(sc))}")
    L.append(f"{ind * lv}res = max(" + ", ".join(f"abs(G_{i}) / max(sc_{i}, 1e-300)" for i in range(n))
             + (", 0.0" if n == 1 else "") + ")")
    L += [f"{ind * lv}if not np.isfinite(res + 0.0 * (" + " + ".join(f"G_{i}" for i in range(n)) + ")):",
          f"{ind * (lv + 1)}return 3, it, res",
          f"{ind * lv}if converged(res, prev, tol):",
          f"{ind * (lv + 1)}conv = True", f"{ind * (lv + 1)}break", f"{ind * lv}prev = res"]
    # second derivatives at the midpoint and the Jacobian S = ∂R_x/∂x (as _midpoint_jac)
    tg, ex, d2M, d2V = [], [], {}, {}
    for a in range(n):
        for b in range(a, n):
            for i in range(nq):
                for j in range(i, nq):
                    e = sp.diff(M[i, j], S.x[a], S.x[b])
                    val = sp.Integer(0) if e == 0 else sym(f"d2M_{a}_{b}_{i}_{j}")
                    if e != 0:
                        tg.append(f"d2M_{a}_{b}_{i}_{j}")
                        ex.append(e)
                    for key in ((a, b, i, j), (b, a, i, j), (a, b, j, i), (b, a, j, i)):
                        d2M[key] = val
            e = sp.diff(S.V, S.x[a], S.x[b])
            tg.append(f"d2V_{a}_{b}")
            ex.append(e)
            d2V[(a, b)] = d2V[(b, a)] = sym(f"d2V_{a}_{b}")
    emit_cse(tg, ex, lv)
    L.append(f"{ind * lv}ig3 = ig2 * ig")
    av = let("av", sum(Ms[(XQ[i], 1)] * v[i] for i in range(n)), lv)
    ajv = [let(f"ajv_{k}", sum(dMs[(k, XQ[i], 1)] * v[i] for i in range(n)), lv) for k in range(n)]
    Sm = {}
    for kk in range(n):
        gk = dMs[(kk, 1, 1)]
        for jj in range(n):
            gj = dMs[(jj, 1, 1)]
            gjk = d2M[(jj, kk, 1, 1)]
            ajkv = sum(d2M[(jj, kk, XQ[i], 1)] * v[i] for i in range(n))
            Gjk = sum(d2M[(jj, kk, XQ[i], XQ[l])] * v[i] * v[l] for i in range(n) for l in range(n))
            hv = (Gjk / 2 - (ajkv * av + ajv[kk] * ajv[jj]) * ig
                  + (ajv[kk] * av * gj + ajv[jj] * av * gk + av * av * gjk / 2) * ig2 - av * av * gj * gk * ig3)
            Av = ajkv * ig - (ajv[kk] * gj + ajv[jj] * gk + av * gjk) * ig2 + 2 * av * gj * gk * ig3
            Kkj = d2V[(kk, jj)] + c * (2 * gk * gj * ig3 - gjk * ig2)
            Sm[(kk, jj)] = let(f"S_{kk}_{jj}", hv + p * Av - Kkj, lv)
    for i in range(n):
        for k in range(n):
            cik = p * dA[(i, k)] + sum(dh[(k, i, j)] * v[j] for j in range(n))
            cki = p * dA[(k, i)] + sum(dh[(i, k, j)] * v[j] for j in range(n))
            qx, qv = (sym(f"qx_{i}_{k}"), sym(f"qv_{i}_{k}")) if forced else (0, 0)
            e = h[(i, k)] + dt / 2 * (cik - cki - qv) - dt * dt / 4 * (Sm[(i, k)] + qx)
            L.append(f"{ind * lv}a_{i}_{k} = {py.doprint(sp.sympify(e))}")
    for cc in range(n):
        row = ", ".join(f"abs(a_{cc}_{j})" for j in range(cc, n))
        L.append(f"{ind * lv}if not (abs(a_{cc}_{cc}) > 1e-13 * max({row}, 0.0)):")
        L.append(f"{ind * (lv + 1)}return -1, it, res    # a small pivot: the generic, pivoted step decides")
        for i in range(cc + 1, n):
            L.append(f"{ind * lv}f_{i}_{cc} = a_{i}_{cc} / a_{cc}_{cc}")
            for j in range(cc + 1, n):
                L.append(f"{ind * lv}a_{i}_{j} -= f_{i}_{cc} * a_{cc}_{j}")
            L.append(f"{ind * lv}G_{i} -= f_{i}_{cc} * G_{cc}")
    for i in range(n - 1, -1, -1):
        terms = " - ".join([f"G_{i}"] + [f"a_{i}_{j} * d_{j}" for j in range(i + 1, n)])
        L.append(f"{ind * lv}d_{i} = ({terms}) / a_{i}_{i}")
    L += [f"{ind * lv}v_{i} -= d_{i}" for i in range(n)]
    L.append(f"{ind * lv}it += 1")
    L += [f"{ind}if not conv:", f"{ind * 2}return 1, maxit, res"]
    # Cholesky test of h at the last midpoint, then the update
    H = [[h[(i, j)] for j in range(n)] for i in range(n)]
    for j in range(n):
        hjj = py.doprint(sp.sympify(H[j][j]))
        s = " - ".join([hjj] + [f"l_{j}_{k} * l_{j}_{k}" for k in range(j)])
        L += [f"{ind}s_ = {s}", f"{ind}if not (s_ > 1e-10 * abs({hjj})):", f"{ind * 2}return 2, it, res",
              f"{ind}l_{j}_{j} = math.sqrt(s_)"]
        for i in range(j + 1, n):
            si = " - ".join([py.doprint(sp.sympify(H[i][j]))] + [f"l_{i}_{k} * l_{j}_{k}" for k in range(j)])
            L.append(f"{ind}l_{i}_{j} = ({si}) / l_{j}_{j}")
    nur = (p - sum(Ms[(XQ[i], 1)] * v[i] for i in range(n))) * ig
    L.append(f"{ind}nu[0] += dt * ({py.doprint(sp.sympify(nur))})")
    if forced:
        L.append(f"{ind}acc[0] += dt * (" + " + ".join(f"q_{i} * v_{i}" for i in range(n)) + ")")
    for i in range(n):
        L += [f"{ind}x[{i}] = x[{i}] + dt * v_{i}", f"{ind}y[{i}] = y_{i} + dt * rx_{i}", f"{ind}work[{i}] = v_{i}"]
    L.append(f"{ind}return 0, it, res")
    return "\n".join(L) + "\n"


def point_terms_python_source(S, slot_symbols) -> str:
    """``point_terms_s(X, V, i, P, p, out)``: the terms of the reduced Lagrangian at one point
    (as the generic ``point_terms`` of mechanics/kernels/reduced.py) in straight-line scalar code:
    out[:n] = h v + pA, out[n:2n] = R_x(X, v), out[2n:4n] the sizes of their terms, for
    v = V[i·n:(i+1)·n]; returns the ν rate."""
    import sympy as sp

    n = len(S.x)
    XQ = [0] + list(range(2, n + 1))
    sym = _sym
    py, _ = _printers()
    sub, L = _scalar_kernel_head(S, slot_symbols, "m", "point_terms_s", "X, V, i, P, p, out",
                                 "The terms at one point as scalar code (routhlab.mechanics.scalarstep).",
                                 POINT_TERMS_DECORATOR)
    ind = "    "
    L += [f"{ind}m_{k} = X[{k}]" for k in range(n)]
    L += [f"{ind}v_{k} = V[i * {n} + {k}]" for k in range(n)]
    L += [f"{ind}P_{k} = P[{k}]" for k in range(len(slot_symbols))]
    L.append(f"{ind}cpp = 0.5 * p * p")
    emit_cse, let = _py_emitters(L, sub, py)
    tg, ex, Ms, dMs, dVs = _first_order_block(S)
    emit_cse(tg, ex, 1)
    L += [f"{ind}ig = 1.0 / M_1_1", f"{ind}ig2 = ig * ig"]
    A, g, dA, h, dh = _schur_terms(n, Ms, dMs, dVs, lambda name, e: let(name, e, 1))
    p = sym("p")
    v = [sym(f"v_{k}") for k in range(n)]
    pr = lambda e: py.doprint(sp.sympify(e))  # noqa: E731
    for k in range(n):
        ra, rb = _rx_parts(n, dA, dh, v, p, k)
        L += [f"{ind}ra_{k} = {pr(ra)}", f"{ind}rb_{k} = {pr(rb)}",
              f"{ind}out[{n + k}] = ra_{k} + rb_{k} - ({pr(g[k])})",
              f"{ind}out[{3 * n + k}] = {pr(sp.Abs(dVs[k]) + sp.Abs(sym('cpp') * dMs[(k, 1, 1)] * sym('ig2')))}"
              f" + abs(ra_{k}) + abs(rb_{k})"]
    for i in range(n):
        L.append(f"{ind}out[{i}] = {pr(p * A[i] + sum(h[(i, j)] * v[j] for j in range(n)))}")
        L.append(f"{ind}out[{2 * n + i}] = {pr(sp.Abs(p * A[i]) + sum(sp.Abs(h[(i, j)] * v[j]) for j in range(n)))}")
    nur = (p - sum(Ms[(XQ[i], 1)] * v[i] for i in range(n))) * sym("ig")
    L.append(f"{ind}return {pr(nur)}")
    return "\n".join(L) + "\n"
