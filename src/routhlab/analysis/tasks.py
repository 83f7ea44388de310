"""What one chunk of a sweep computes: the relative equilibria and verdicts at each grid point
(``equilibria``), or a Monte-Carlo ensemble about one equilibrium (``ensemble``).

A chunk is a list of grid points (dicts of parameter values) and returns a dict of NumPy
arrays with a leading ``point`` axis; :mod:`.sweep` writes it to its own netCDF file.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ..equilibria import EquilibriumError, relative_equilibria
from ..equilibria.core import analyse_equilibrium
from ..equilibria.solve import RadiusSystem, MomentumSystem, newton, wrap
from ..mechanics import mechanics
from ..model import ModelError
from ..model.builders import BUILDERS, with_keyword
from ..paper import DEFAULT_EQUILIBRIUM, LABELS
from ..stability.linear import VERDICTS  # verdict codes stored in atlases (−1: no equilibrium in that slot)

MAX_EQ = 16


def build_model(spec: dict, point: dict):
    """The builder model of ``spec`` ({'builder', 'parameters'}) with the point's builder keywords set."""
    kwargs = dict(spec["parameters"])
    for k, v in point.items():
        if k in ("radius", "momentum"):
            continue
        kwargs = with_keyword(kwargs, k, float(v))
    sig = inspect.signature(BUILDERS[spec["builder"]]).parameters
    return BUILDERS[spec["builder"]](**{k: v for k, v in kwargs.items() if k in sig})


def _size(spec: dict) -> int:
    """The number of reduced coordinates of the sweep's model (its base parameters)."""
    return build_model(spec, {}).n


def _problem(point: dict, opts: dict):
    if "radius" in point:
        return "radius", float(point["radius"])
    if "momentum" in point:
        return "momentum", float(point["momentum"])
    if opts.get("momentum") is not None:
        return "momentum", float(opts["momentum"])
    return "radius", float(opts.get("radius", 1.0))


def _record(e, n):
    spec = np.asarray(e.spectrum)
    fin = spec[np.isfinite(spec)]
    max_re = float(np.max(fin.real)) if fin.size else 0.0
    return {"label": e.family, "x": np.asarray(e.x, float), "orbital_rate": float(e.orbital_rate),
            "momentum": float(e.momentum), "verdict": VERDICTS.index(e.verdict) if e.verdict in VERDICTS else -1,
            "max_real": max_re, "min_hessian": float(np.min(e.hessian_eigenvalues)),
            "spectrum": np.pad(spec.astype(complex), (0, 2 * n - len(spec)), constant_values=np.nan)[:2 * n]}


def _continue(model, problem, value, prev):
    """Newton from the previous point's equilibria (grid continuation); None if any fails."""
    mech = mechanics(model)
    system = RadiusSystem(mech, value) if problem == "radius" else MomentumSystem(mech, value)
    out = []
    for rec in prev:
        if problem == "radius":
            u0 = np.concatenate([rec["x"][1:], [rec["orbital_rate"] ** 2]])
        else:
            u0 = np.asarray(rec["x"], float).copy()
        res = newton(system, u0, maxit=30)
        if not (res.converged and system.valid(res.u)):
            return None
        u = res.u.copy()
        u[system.angle_index] = wrap(u[system.angle_index])
        x = system.x(u)
        if any(np.max(np.abs(np.angle(np.exp(1j * (x[1:] - o.x[1:]))))) < 1e-6 and abs(x[0] - o.x[0]) < 1e-9 * x[0]
               for o in out):
            return None                                      # two branches merged: re-solve from scratch
        e = analyse_equilibrium(mech, x, system.momentum(u), rec["label"], float(res.residual))
        out.append(e)
    return out


def equilibria_chunk(spec: dict, points: list[dict], opts: dict) -> dict:
    """Every relative equilibrium and its verdict at each point (see :data:`VERDICTS`)."""
    n = None
    rows = []
    prev = None
    refresh = int(opts.get("refresh", 32))
    mode = opts.get("mode", "continuation")
    for k, pt in enumerate(points):
        problem, value = _problem(pt, opts)
        eqs, status = None, "ok"
        try:
            model = build_model(spec, pt)       # a point where the model cannot be built fails alone
            n = model.n
            if mode == "continuation" and prev and k % refresh:
                eqs = _continue(model, problem, value, prev)
            if eqs is None:
                kw = {problem: value}
                found = relative_equilibria(model, starts=int(opts.get("starts", 16)), samples=1, **kw)
                eqs = list(found)
        except (EquilibriumError, ModelError, ValueError) as exc:
            eqs, status = [], f"error: {exc}"[:200]
        recs = [_record(e, model.n) for e in eqs][:MAX_EQ]
        rows.append((recs, status))
        prev = recs if recs and status == "ok" else None
    K = len(points)
    n = n or _size(spec)
    out = {
        "n_equilibria": np.array([len(r) for r, _ in rows], np.int16),
        "status": np.array([s for _, s in rows], dtype=object),
        "label": np.full((K, MAX_EQ), "", dtype=object),
        "x": np.full((K, MAX_EQ, n), np.nan),
        "orbital_rate": np.full((K, MAX_EQ), np.nan),
        "momentum": np.full((K, MAX_EQ), np.nan),
        "verdict": np.full((K, MAX_EQ), -1, np.int8),
        "max_real_part": np.full((K, MAX_EQ), np.nan),
        "min_hessian_eigenvalue": np.full((K, MAX_EQ), np.nan),
        "spectrum_real": np.full((K, MAX_EQ, 2 * n), np.nan),
        "spectrum_imag": np.full((K, MAX_EQ, 2 * n), np.nan),
        "verdict_by_label": np.full((K, len(LABELS)), -1, np.int8),
    }
    for i, (recs, _) in enumerate(rows):
        for j, r in enumerate(recs):
            out["label"][i, j] = r["label"]
            out["x"][i, j] = r["x"]
            out["orbital_rate"][i, j] = r["orbital_rate"]
            out["momentum"][i, j] = r["momentum"]
            out["verdict"][i, j] = r["verdict"]
            out["max_real_part"][i, j] = r["max_real"]
            out["min_hessian_eigenvalue"][i, j] = r["min_hessian"]
            out["spectrum_real"][i, j] = r["spectrum"].real
            out["spectrum_imag"][i, j] = r["spectrum"].imag
            if r["label"] in LABELS:
                li = LABELS.index(r["label"])
                # the least stable member of that label (families report one sample)
                cur = out["verdict_by_label"][i, li]
                if cur < 0 or r["verdict"] in (0, 1):
                    out["verdict_by_label"][i, li] = r["verdict"]
    return out


def ensemble_chunk(spec: dict, points: list[dict], opts: dict) -> dict:
    """Monte-Carlo perturbations of one equilibrium per point, integrated for ``orbits`` orbits.

    Perturbations: δr = amplitude·r·N(0,1), δangle = amplitude·N(0,1) rad, δẋ = ω × the same.
    A member that fails (Newton, a singular chart, escape through r ≤ 0) is marked not ok and
    frozen at the equilibrium; its entries are NaN. Per member: the largest deviation
    (|δr|/r and |δangle|) at the segment ends, the
    relative energy error, and a finite-time Lyapunov exponent from a shadow trajectory
    (offset δ₀ renormalised at each segment end: Benettin's method on the integrator's map).
    """
    from ..integrators.ensemble import simulate_ensemble
    import numba
    threads = opts.get("threads")
    if threads:
        numba.set_num_threads(int(threads))
    members = int(opts.get("members", 64))
    orbits = float(opts.get("orbits", 100))
    segments = int(opts.get("segments", 10))
    per_orbit = int(opts.get("steps_per_orbit", 32))
    amp = float(opts.get("amplitude", 1e-3))
    label = opts.get("equilibrium", DEFAULT_EQUILIBRIUM)
    method = opts.get("method", "midpoint")
    d0 = float(opts.get("shadow_offset", 1e-8))
    K = len(points)
    res = {k: np.full((K, members), np.nan) for k in ("max_deviation", "energy_error", "ftle")}
    res["ok"] = np.zeros((K, members), bool)
    summary = {"x_e": [], "status": []}
    n = None
    for i, pt in enumerate(points):
        problem, value = _problem(pt, opts)
        try:
            model = build_model(spec, pt)       # a point where the model cannot be built fails alone
            n = model.n
            eqs = relative_equilibria(model, starts=int(opts.get("starts", 16)), samples=1, **{problem: value})
        except (EquilibriumError, ModelError, ValueError) as exc:
            summary["x_e"].append(np.full(n if n is not None else _size(spec), np.nan))
            summary["status"].append(f"error: {exc}"[:200])
            continue
        cand = [e for e in eqs if e.family == label]
        if not cand:
            summary["x_e"].append(np.full(n, np.nan))
            summary["status"].append(f"no equilibrium {label!r} at this point")
            continue
        e = cand[0]
        mech = mechanics(model)
        red = mech.reduce(e.momentum)
        scale = np.ones(n)                                     # δr relative to r, angles in radians
        scale[0] = e.x[0]
        rng = np.random.default_rng(int(opts.get("seed", 0)) + 7919 * int(pt.get("_index", i)))
        dx = amp * rng.normal(size=(members, n)) * scale
        w = e.orbital_rate
        dxd = amp * w * rng.normal(size=(members, n)) * scale
        x0 = e.x + dx
        xd0 = dxd
        twin = np.zeros((members, n))
        twin[:, 0] = d0 * scale[0]
        X = np.concatenate([x0, x0 + twin])
        XD = np.concatenate([xd0, xd0])
        T = 2 * math.pi / w
        dt = T / per_orbit
        seg_steps = max(1, int(round(orbits * per_orbit / segments)))
        E0 = None
        maxdev = np.zeros(members)
        logsum = np.zeros(members)
        ok = np.ones(members, bool)
        for s in range(segments):
            ens = simulate_ensemble(model, X, XD, momentum=e.momentum, t_end=seg_steps * dt, dt=dt, method=method)
            if E0 is None:
                E0 = ens.energy0[:members].copy()
            good = (ens.status == "ok") & (ens.x[:, 0] > 0)
            ok &= good[:members] & good[members:]
            alive = np.concatenate([ok, ok])
            X = np.where(alive[:, None], ens.x, np.concatenate([e.x[None, :]] * (2 * members)))
            XD = np.zeros_like(X)
            for k in np.nonzero(alive)[0]:
                try:
                    XD[k] = red.velocity(X[k], ens.y[k])
                except ValueError:                             # singular or invalid state: the member failed
                    ok[k % members] = False
            dev = np.max(np.abs(np.angle(np.exp(1j * (X[:members] - e.x)))) / scale, axis=1)
            dev[~ok] = np.nan
            maxdev = np.fmax(maxdev, dev)
            # shadow offset in the scaled phase space, renormalised to d0
            dz = np.concatenate([(X[members:] - X[:members]) / scale, (XD[members:] - XD[:members]) / (scale * w)], axis=1)
            g = np.linalg.norm(dz, axis=1)
            g = np.where(ok & np.isfinite(g) & (g > 0), g, d0)
            logsum += np.log(g / d0)
            X[members:] = X[:members] + (X[members:] - X[:members]) * (d0 / np.maximum(g, 1e-300))[:, None]
            XD[members:] = XD[:members] + (XD[members:] - XD[:members]) * (d0 / np.maximum(g, 1e-300))[:, None]
            Eend = ens.energy[:members]
        res["max_deviation"][i] = np.where(ok, maxdev, np.nan)
        res["energy_error"][i] = np.where(ok, np.abs(Eend - E0) / np.abs(E0), np.nan)
        res["ftle"][i] = np.where(ok, logsum / (segments * seg_steps * dt), np.nan)
        res["ok"][i] = ok
        summary["x_e"].append(np.asarray(e.x, float))
        summary["status"].append("ok")
    out = {k: v for k, v in res.items()}
    out["x_e"] = np.array(summary["x_e"]) if summary["x_e"] else np.zeros((K, n or _size(spec)))
    out["status"] = np.array(summary["status"], dtype=object)
    return out


TASKS = {"equilibria": equilibria_chunk, "ensemble": ensemble_chunk}
