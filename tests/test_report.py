"""routhlab reproduce sanyal2004 (skeleton of issue 6): runs end to end, every table entry
matches the library, errata follow the evidence, the report's figures and links resolve."""

import json
import math
import re

import pytest

import routhlab as rl
from routhlab.equilibria import relative_equilibria
from routhlab.report import metric_errata, reproduce


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    return out, reproduce(out, quick=True)


def test_files_written(report):
    out, res = report
    for f in ("report.md", "report.html", "data/tables.json", "data/errata.json", "data/families.csv",
              "data/simulations.json", "data/long_x2.nc"):
        assert (out / f).is_file(), f
    assert not list(out.rglob("*.tmp"))


def test_table_entries_match_the_library(report):
    out, res = report
    tables = json.loads((out / "data" / "tables.json").read_text())
    for metric in ("paper", "lagrangian"):
        eqs = relative_equilibria(rl.models.hinged_pair(length=0.005, metric=metric), radius=1.0, samples=1)
        rows = {r["family"]: r for r in tables["families"] if r["metric"] == metric}
        for e in eqs.isolated:
            assert rows[e.family]["omega2"] == pytest.approx(e.orbital_rate**2, rel=1e-13)
            assert rows[e.family]["verdict"] == e.verdict
        x4 = eqs.family("x4").at(alpha=math.pi / 6)
        assert rows["x4"]["omega2"] == pytest.approx(x4.orbital_rate**2, rel=1e-13)
        assert rows["x4"]["verdict"] == x4.verdict
    for r in tables["families"]:
        assert r["omega2"] == pytest.approx(r["omega2_paper"], rel=1e-11)
        assert r["p2"] == pytest.approx(r["p2_paper"], rel=1e-11)
    rates = {r["equilibrium"]: r for r in tables["rates"]}
    assert abs(rates["x4"]["routhlab"] - 0.9935351719) < 1e-9
    assert abs(rates["x2"]["routhlab"] - 1.0000375009) < 1e-9


def test_errata_follow_the_evidence(report):
    _, res = report
    by = {e["key"]: e for e in res["errata"]}
    assert not by["inertia-factor-2"]["agrees"]
    assert by["inertia-factor-2"]["evidence"]["max |M − (49)|"] == pytest.approx(0.005**2, rel=1e-12)
    assert not by["prop1-gyroscopic"]["agrees"] and "spectrally stable" in by["prop1-gyroscopic"]["routhlab"]
    assert not by["prop3-kbb"]["agrees"] and not by["curvature-68"]["agrees"]
    assert not by["collinear-chart"]["agrees"]
    # (64), (66) carry the factor 2: (66) is exactly the printed metric's h, ml² off the physical one
    ev = by["factor-2-64-66"]["evidence"]
    assert not by["factor-2-64-66"]["agrees"] and ev["max |h − (66)|"] == pytest.approx(0.005**2, rel=1e-10)
    assert ev["max |h(printed metric) − (66)|"] < 1e-17
    # (82), the scaled M̄ of §7's scheme, is the printed metric's h too (its α, β block and M̄₁₁)
    ev = by["factor-2-82"]["evidence"]
    assert not by["factor-2-82"]["agrees"] and ev["max |h − (82)|"] == pytest.approx(0.005**2, rel=1e-10)
    assert ev["max |h(printed metric) − (82)|"] < 1e-15
    # Appendix (84)–(87): 23 of the 24 printed symbols are the printed metric's, Γ¹₁₂ is not (its printed
    # value is −1.2 … −3.6 times the computed one at the erratum's 8 states; session 12)
    ev = by["appendix-84"]["evidence"]
    per = ev["max relative difference per symbol"]
    assert not by["appendix-84"]["agrees"] and len(per) == 24
    assert per["112"] > 0.5 and max(v for k, v in per.items() if k != "112") < 1e-9
    assert max(ev["printed/computed Γ¹₁₂"]) < 0 and ev["max |2 det M/(l⁴ f) − 1|"] < 1e-12
    assert ev["max |Γ¹₁₂| physical"] < 1e-12 and ev["max relative difference of the correct Γ¹₁₂"] < 1e-8
    # Props. 2 and 4: a Hamiltonian spectrum has no stable direction without an unstable one
    for key in ("prop2-manifolds", "prop4-manifolds"):
        assert not by[key]["agrees"] and by[key]["evidence"]["stable"] == 0 and by[key]["evidence"]["unstable"] == 0
    # eq. (48) is not the printed-metric model's energy: it varies far more than that energy's rounding drift
    ev = by["energy-48"]["evidence"]
    assert not by["energy-48"]["agrees"] and ev["status"] == "ok"
    assert ev["relative variation of (48)"] > 1e3 * ev["relative variation of (49)-energy"]
    assert ev["relative variation of (49)-energy"] < 1e-12
    # §6.3.2 "non-integrable": a positive Lyapunov exponent of the printed-metric pair between libration and
    # rotation of its links, at two step sizes (measured 1.50/1.18 and 2.68/2.20 per orbit at α̇ = 1.5, 2;
    # librating/rotating members 4e-4 … 8e-3), and the physical massless pair's four Kepler integrals
    ev = by["nonintegrable-printed"]["evidence"]
    assert by["nonintegrable-printed"]["agrees"] and {1.5, 2.0} <= set(ev["chaotic rates"])
    assert {0.01, 0.3} <= set(ev["regular rates"])
    for row in ev["rows"]:
        lam = [v for k, v in row.items() if k.startswith(("FTLE per orbit", "same, dt halved"))]
        rate = next(v for k, v in row.items() if k.startswith("shape rate"))
        assert (min(lam) > 0.5) if rate in (1.5, 2.0) else (max(lam) < 0.05), (rate, lam)
    ev = by["integrable-physical"]["evidence"]
    assert not by["integrable-physical"]["agrees"] and ev["max relative change of E₁, L₁, E₂, L₂"] < 1e-12
    assert ev["max separation / 2l"] < 1.0                    # slack all along: no tension, two free particles
    # §7 against its own figures (axes: the tick labels of the extracted text, paper.SECTION7_AXES; curves:
    # the printed-metric dynamics, gauss8): the stated durations are shorter than every figure's time axis
    ev = by["section7-durations"]["evidence"]["rows"]
    assert not by["section7-durations"]["agrees"]
    assert next(r for r in ev if r["case"] == "x2")["orbits"] == pytest.approx(4 / (2 * math.pi))   # > ½ orbit
    assert all(r["their τ axis ends at"] > r["text, in τ"] for r in ev)
    rows = by["section7-figures"]["evidence"]["rows"]
    fit = {(r["figure"], r["quantity"]): r for r in rows}
    assert len(rows) == 15 and all(r["status"] == "ok" for r in rows)
    assert all(r["fits"] for r in rows if r["figure"] in (5, 6, 9, 10, 11, 12))
    # x₄'s figures 7–8 hold only the start: ρ falls (computed 0.999906 at τ = 1.5) where the axis rises
    assert not fit[(7, "rho")]["fits"] and 0.8 < fit[(7, "rho")]["inside the axis up to τ"] < 1.3
    assert not by["section7-figures"]["agrees"] and fit[(8, "alpha")]["fits"]
    assert len(by["cross-references"]["evidence"]["rows"]) == 6 and not by["cross-references"]["agrees"]
    # one JSON type for agrees (a numpy bool was written as 0.0/1.0)
    assert all(isinstance(e["agrees"], bool) for e in json.loads((report[0] / "data" / "errata.json").read_text()))
    # the real pairs of the printed-metric x₄, x₅ are in the report's text (DESIGN §4: ±0.502 for x₄)
    text = (report[0] / "report.md").read_text()
    m4 = re.search(r"x4 \(paper metric, α = π/6\) has the real pair s = ±([0-9.]+)", text)
    assert m4 and float(m4.group(1)) == pytest.approx(0.502, abs=5e-4)
    m5 = re.search(r"x5 \(paper metric, α = π/6\) has the real pair s = ±([0-9.]+)", text)
    assert m5 and float(m5.group(1)) == pytest.approx(0.606, abs=5e-4)
    # the report's first six entries are metric_errata's for the physical pair; with a model for which the
    # printed metric is right (metric_model, which errata() passes to metric_errata), those entries agree
    phys = metric_errata()
    assert [(e.key, e.agrees) for e in phys] == [(e["key"], e["agrees"]) for e in res["errata"][:6]]
    ok = {e.key: e for e in metric_errata(metric_model=rl.models.hinged_pair(length=0.005, metric="paper"))}
    assert ok["inertia-factor-2"].agrees and ok["collinear-chart"].agrees and ok["factor-2-64-66"].agrees
    assert ok["factor-2-82"].agrees and not any(e.agrees for e in phys[:4])


def test_report_figures_and_links(report):
    out, res = report
    page = (out / "report.html").read_text()
    imgs = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(imgs) == len(res["figures"]) == 8      # 7 of §7 and the runs, 1 of the manoeuvre
    import base64

    for _, b64 in imgs:
        assert base64.b64decode(b64)[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<b>" in page and "**" not in page and "\\u2212" not in page  # inline markdown rendered
    md = (out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) == 8 and all((out / link).is_file() for link in links)


def test_report_reads_like_a_report(report):
    """Issue 14: no raw JSON, cut-off strings or escaped Unicode in the body; evidence as small tables;
    figures at ≥ 150 dpi with units on their axes; "agree (other reason))" and "here.." gone;
    provenance at the top."""
    out, res = report
    md = (out / "report.md").read_text()
    body = md.split("## Provenance", 1)[1]
    assert '{"' not in body and "\\u" not in body and "`{" not in body
    assert "(other reason))" not in body and "— agree (other reason)" in body     # was "agree (other reason))"
    assert ".." not in body.replace("...", "")                                     # was "here.."
    assert md.index("## Provenance") < md.index("## Relative equilibria")
    assert re.search(r"\| git commit \| [0-9a-f]{12}|\| git commit \| unknown", md)
    table = []                                               # every table: the same number of cells per row
    for ln in body.splitlines() + [""]:
        if ln.startswith("|"):
            table.append(len(ln.strip().strip("|").split("|")))
        elif table:
            assert len(set(table)) == 1, (table, ln)         # "max |M − (49)|" split a row (found by review)
            table = []
    for e in res["errata"]:                                  # each erratum: its evidence as a table
        assert f"### {e['where']}" in md
    imgs = re.findall(r"!\[([^\]]+)\]\(data/([^)]+)\)", md)
    for name, f in imgs:
        assert f"*Figure ({name}): " in md
        import struct
        w = struct.unpack(">I", (out / "data" / f).read_bytes()[16:20])[0]
        assert w >= 7 * 150, (f, w)                          # 150 dpi (the narrowest figure is 7 in)
    for lab, figs in (("x2", "5 and 6"), ("x4", "7 and 8"), ("x1", "9 and 10"), ("x3", "11 and 12")):
        assert f"figures {figs}" in res["captions"][f"sim_{lab}"]


def test_report_renders_in_a_real_browser(report):
    """Debian's chromium (installed by .ci/run / test.sh) loads report.html headless: the page
    renders, every figure decodes (naturalWidth > 0), and a screenshot is kept as an artifact."""
    import shutil
    import subprocess
    from pathlib import Path

    out, res = report
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("Debian's chromium is not installed: run tools/ensure-chromium.sh (.ci/run and test.sh do)")
    probe = out / "probe.html"
    page = (out / "report.html").read_text()
    script = ("<script>window.addEventListener('load',function(){var im=document.images,ok=0,cap=0;"
              "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;"
              "var f=im[i].closest('figure');var c=f&&f.querySelector('figcaption');"
              "if(c&&c.textContent.indexOf('paper')>=0&&c.getBoundingClientRect().top>=im[i].getBoundingClientRect()"
              ".bottom-1)cap++;}"
              "document.body.setAttribute('data-images',ok+'/'+im.length);"
              "document.body.setAttribute('data-captions',cap+'/'+im.length);"
              "document.body.setAttribute('data-th',document.querySelectorAll('th').length);"
              "var t=document.querySelector('table');"
              "document.body.setAttribute('data-prov',t?t.textContent.replace(/\\s+/g,' '):'');"
              "document.body.setAttribute('data-h1',document.querySelector('h1').textContent);});</script>")
    probe.write_text(page.replace("</body>", script + "</body>"))
    flags = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000"]
    dom = subprocess.run(flags + ["--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120).stdout
    n = len(res["figures"])
    assert f'data-images="{n}/{n}"' in dom, dom[:500]
    # every figure has a caption below it that says which figure of the paper it is (or that none is)
    assert f'data-captions="{n}/{n}"' in dom, re.findall(r'data-captions="[^"]*"', dom)
    assert int(re.search(r'data-th="(\d+)"', dom).group(1)) >= 10           # header cells in the tables
    prov = re.search(r'data-prov="([^"]*)"', dom).group(1)                   # the first table: provenance
    assert all(k in prov for k in ("routhlab version", rl.__version__, "git commit", "date", "command", "mode",
                                   "quick", "machine", "software", "Numba")), prov
    assert "re-derived with routhlab" in dom
    artifacts = Path(__file__).resolve().parents[1] / "test-artifacts"
    artifacts.mkdir(exist_ok=True)
    shot = artifacts / "report.png"
    subprocess.run(flags + ["--window-size=1200,2400", f"--screenshot={shot}", (out / "report.html").as_uri()],
                   capture_output=True, timeout=120)
    assert shot.is_file() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20000


def test_normal_form_table_matches_the_library(report):
    from routhlab.normalform.stability import nonlinear_stability
    out, res = report
    tables = json.loads((out / "data" / "tables.json").read_text())
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    for row in tables["normal_forms"]:
        ns = nonlinear_stability(model, row["x"], row["momentum"], 4)
        assert row["verdict"] == ns.verdict and row["kinds"] == list(ns.normal_form.kinds)
        assert row["frequencies"] == pytest.approx(ns.normal_form.frequencies.tolist(), rel=1e-9)
        assert row["centre_leading_form"] == ns.centre.format()
    sims = json.loads((out / "data" / "simulations.json").read_text())
    for lab in ("x1", "x3"):
        s = sims[f"{lab}_physical"]
        assert s["singular_at_equilibrium"] and not s["links_taut"] and s["tension"] == "zero (slack links)"


def test_simulations_in_report_are_ok(report):
    _, res = report
    for lab in ("x1", "x2", "x3", "x4"):
        for meth, s in res["simulations"][lab].items():
            assert s["status"] == "ok", (lab, meth)
            assert s["max_rel_energy_error"] < 1e-8
    assert res["simulations"]["long_x2"]["max_rel_energy_error"] < 1e-12
    phys = res["simulations"]["x2_physical"]
    assert phys["singular_directions"] and phys["locked_status"] == "ok"
    # the rigid dumbbell librates more slowly than the printed-metric pair (α moves differently)
    assert phys["alpha_final_locked"] != pytest.approx(phys["alpha_final_printed"], rel=1e-3)


def test_report_control_section_matches_the_library(report):
    """The section the paper left for later: x₄ and x₅ held by the hinge torque. Entries equal the
    library's LQR (recomputed here), the closed loop stays near the equilibrium, the free one leaves."""
    import numpy as np

    out, res = report
    rows = {r_["equilibrium"]: r_ for r_ in res["tables"]["control"]}
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    eqs = relative_equilibria(model, radius=1.0)
    for label in ("x4", "x5"):
        ctl = rl.control.lqr(model, eqs.family(label).at(alpha=math.pi / 6), "hinge")
        np.testing.assert_allclose(rows[label]["gain"], ctl.gain, rtol=1e-9, atol=1e-14)
        assert rows[label]["controllable"] == ctl.controllable
        assert rows[label]["closed_loop_status"] == "ok" and rows[label]["max_deviation"] < 2e-3
        assert rows[label]["free_status"] != "ok" or rows[label]["free_deviation_end"] > 0.1
    assert rows["x4"]["controllable"] and not rows["x5"]["controllable"]
    assert rows["x4"]["deviation_after_5_orbits"] < 1e-4
    assert "x₄ and x₅ held by the hinge torque" in (out / "report.md").read_text()


def test_report_manoeuvre_section(report):
    """The fuel-free manoeuvre: converged, the DOP853 replay reaches the energy target with the body
    back at rest and p exact, and afterwards the orbit keeps it — its mean semi-major axis up by the
    Kepler value 2ΔE·a²/(μM) to the body's O(ε²) share (ε = 0.05: measured 2.5 %)."""
    out, res = report
    r_ = res["tables"]["manoeuvre"]
    assert r_["converged"] and r_["after_status"] == "ok"
    assert r_["achieved_replay"] == pytest.approx(r_["target_energy"], rel=1e-8)
    assert r_["achieved_reference"] == pytest.approx(r_["target_energy"], rel=1e-5)
    assert r_["body_rest_error_reference"] < 1e-6 and r_["momentum_error_reference"] < 1e-12
    assert r_["mean_da_after"] == pytest.approx(r_["kepler_da"], rel=0.1)
    assert "an orbit manoeuvre without fuel" in (out / "report.md").read_text()
    assert (out / "data" / "manoeuvre.png").is_file()


def test_cli_reproduce(tmp_path):
    from typer.testing import CliRunner

    from routhlab.cli import app

    res = CliRunner().invoke(app, ["reproduce", "nature2020", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "unknown paper" in res.output


def test_analyze_a_model_file(tmp_path):
    """The general pipeline on the example TOML model: every equilibrium of the library appears
    with its verdict, and each stable one is simulated and stays close."""
    from pathlib import Path

    from routhlab.report import analyze

    path = Path(__file__).resolve().parents[1] / "examples" / "three_link_chain.toml"
    model = rl.load_model(path)
    doc = analyze(model, tmp_path, radius=1.0, orbits=1.0)
    eqs = relative_equilibria(model, radius=1.0, samples=2)
    assert [d["verdict"] for d in doc["equilibria"]] == [e.verdict for e in eqs]
    stable = [e for e in eqs if e.verdict in ("nonlinearly stable", "stable modulo family", "spectrally stable")]
    assert len(doc["simulations"]) == len(stable) >= 1
    for s in doc["simulations"].values():
        assert s["status"] == "ok" and s["max_deviation"] < 1e-2 and s["max_rel_energy_error"] < 1e-12
    assert (tmp_path / "report.md").is_file() and (tmp_path / "analysis.json").is_file()


def test_analyze_gives_normal_forms_at_degenerate_equilibria(tmp_path):
    """analyze on the printed-metric hinged pair: x1 and x3 are degenerate, and their normal-form
    verdicts are the normal-form layer's own."""
    from routhlab.normalform.stability import nonlinear_stability
    from routhlab.report import analyze

    model = rl.models.hinged_pair(length=0.005, metric="paper")
    doc = analyze(model, tmp_path, radius=1.0, orbits=0.5)
    assert set(doc["normal_forms"]) == {"x1", "x3"}
    eqs = relative_equilibria(model, radius=1.0, samples=2)
    for lab, d in doc["normal_forms"].items():
        e = eqs.by_family(lab)[0]
        ns = nonlinear_stability(model, e.x, e.momentum, 4)
        assert d["verdict"] == ns.verdict == "unstable (suggested)" and d["degree_of_resonance"] == 2
    assert "Normal forms at the degenerate equilibria" in (tmp_path / "report.md").read_text()


def test_taut_x2_links_stay_in_tension(report):
    """The locked taut x₂ (rigid dumbbell): at the exact equilibrium the link tensions are the closed forms
    T_out = mω²(r + l) − μm/(r + l)², T_in = μm/(r − l)² − mω²(r − l) (radial force balance of each tip);
    along the §7 perturbation they stay within 0.7 % of 3mω²l = 0.0150011 (measured 0.0149014 … 0.0151012 in 2 and
    in 20 orbits), > 0: the rigid reduction is consistent."""
    import numpy as np
    from routhlab.report.sanyal2004 import link_tension, taut_x2_tension

    l = 0.005
    model = rl.models.hinged_pair(length=l).locked("hinge", math.pi)
    (eq,) = [e for e in relative_equilibria(model, radius=1.0) if abs(math.sin(e.x[1])) < 1e-12 and math.cos(e.x[1]) > 0]
    w = eq.orbital_rate
    tr = rl.simulate(model, eq.x, [0.0, 0.0], nu_dot0=w, t_end=1.0, dt=0.1, method="gauss8")
    T = link_tension(model, tr)
    np.testing.assert_allclose(T[:, 0], w**2 * (1 + l) - 1 / (1 + l) ** 2, rtol=1e-9)
    np.testing.assert_allclose(T[:, 1], 1 / (1 - l) ** 2 - w**2 * (1 - l), rtol=1e-9)
    row = taut_x2_tension(orbits=2.0)
    assert row["status"] == "ok" and row["min"] > 0
    assert abs(row["min"] / row["three_m_omega2_l"] - 1) < 7e-3 and abs(row["max"] / row["three_m_omega2_l"] - 1) < 7e-3
    assert row["max"] - row["min"] > 1e-4                  # the perturbation is felt
    t = report[1]["tables"]["tension"]
    assert t["min"] == pytest.approx(row["min"], rel=1e-12)
    assert "always > 0, so the rigid reduction is consistent" in (report[0] / "report.md").read_text()
