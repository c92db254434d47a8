"""codesign fit-actuator: least-squares fit of scaling-law parameters to datasheet points."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from codesign import DataError
from codesign.records.catalogue import default_catalogue, load_catalogue
from codesign.study.fit_actuator import fit, load_fit_file

POINTS = [(30.0, 60.0), (50.0, 150.0), (80.0, 100.0), (120.0, 300.0), (160.0, 40.0)]


def eq29_conventional(p, i, T, laws):
    """Eq 29 for a conventional actuator, written out here (independent of actuator_laws)."""
    tau_m = p["tau_m_c_ref"] * (T / (p["OL_m"] * i) / p["T_m_c_ref"]) ** laws.motor_torque_density_exponent
    return T / (p["OL_m"] * i * tau_m) + T / (p["OL_g"] * p["tau_g_r_c"]) + T / (p["OL_g"] * p["tau_f_c"])


def eq53_conventional(p, i, T, laws, zeta):
    g, d = -laws.torque_to_inertia_exponent, laws.gearing_diameter_exponent
    rotor = T * i ** (1 - g) / zeta * (T / p["T_ref"]) ** g
    return rotor, rotor + T * p["k"] * T ** d * i ** 2 / (p["tau_g"] * p["OL_g"])


def write_fit(tmp_path, truth_mass, truth_inertia, fit_names, quantities=("mass", "output_inertia"), noise=0.0):
    laws = default_catalogue().laws
    rng = np.random.default_rng(0)
    lines = ['[actuator]', 'name = "fitted"', 'base = "hd"', f"fit = {json.dumps(fit_names)}", ""]
    for i, T in POINTS:
        m = eq29_conventional(truth_mass, i, T, laws)
        rotor, out = eq53_conventional(truth_inertia, i, T, laws, truth_inertia["zeta_ref"] * 1000.0)
        vals = {"mass": m, "output_inertia": out, "rotor_inertia": rotor / i ** 2}
        lines += ["[[points]]", f"ratio = {i}", f"torque = {T}"]
        lines += [f"{q} = {vals[q] * (1 + noise * rng.normal())!r}" for q in quantities]
    f = tmp_path / "fit.toml"
    f.write_text("\n".join(lines) + "\n")
    return f


def test_fit_recovers_known_parameters(tmp_path):
    hd = default_catalogue().technology("hd")
    truth_m = {**hd.mass, "tau_m_c_ref": 1.3, "tau_g_r_c": 55.0}
    # tau_g of Eq 49 is the gearbox's tau_g,r,c for a conventional actuator: the truth keeps them tied
    truth_i = {**hd.inertia, "k": 4.0e-6, "zeta_ref": 20.0, "tau_g": 55.0}
    names = ["mass.tau_m_c_ref", "mass.tau_g_r_c", "inertia.k", "inertia.zeta_ref"]
    f = write_fit(tmp_path, truth_m, truth_i, names, quantities=("mass", "output_inertia", "rotor_inertia"))
    res = fit(load_fit_file(f, default_catalogue()), default_catalogue().laws)
    want = {"mass.tau_m_c_ref": 1.3, "mass.tau_g_r_c": 55.0, "inertia.k": 4.0e-6, "inertia.zeta_ref": 20.0}
    for k, v in want.items():
        assert res["parameters"][k] == pytest.approx(v, rel=1e-7), k
    assert res["max_abs_relative_residual"] < 1e-9 and res["identifiable"]


def test_noisy_fit_reports_residuals_and_output_loads(tmp_path, capsys):
    from codesign.cli import main
    hd = default_catalogue().technology("hd")
    truth_m = {**hd.mass, "tau_g_r_c": 70.0}
    f = write_fit(tmp_path, truth_m, dict(hd.inertia), ["mass.tau_g_r_c"], quantities=("mass",), noise=0.03)
    out = tmp_path / "cat.toml"
    assert main(["fit-actuator", str(f), "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    r = np.array([p["relative_residual"] for p in res["points"]])
    assert 0.001 < res["rms_relative_residual"] < 0.1
    assert res["rms_relative_residual"] == pytest.approx(float(np.sqrt(np.mean(r ** 2))), rel=1e-12)
    assert res["parameters"]["mass.tau_g_r_c"] == pytest.approx(70.0, rel=0.15)
    cat = load_catalogue(out)
    tech = cat.technology("fitted")
    assert tech.mass["tau_g_r_c"] == pytest.approx(res["parameters"]["mass.tau_g_r_c"], rel=1e-15)
    assert tech.inertia["tau_g"] == tech.mass["tau_g_r_c"]           # tied (one quantity, two names)
    # self-contained: the base's motor travels with the file, under the technology's own name
    assert tech.kind == "conventional" and cat.motor_of(tech) == dataclasses.replace(
        default_catalogue().motor_of(hd), name=tech.motor)
    assert main(["actuator", "fitted", "--ratio", "50", "--torque", "150", "--catalogue", str(out)]) == 0


def test_unidentifiable_fit_is_flagged(tmp_path):
    """tau_g_r_c and tau_f_c enter Eq 29 only through 1/tau_g_r_c + 1/tau_f_c: not separable."""
    hd = default_catalogue().technology("hd")
    f = write_fit(tmp_path, dict(hd.mass), dict(hd.inertia), ["mass.tau_g_r_c", "mass.tau_f_c"], ("mass",))
    res = fit(load_fit_file(f, default_catalogue()), default_catalogue().laws)
    assert not res["identifiable"] and res["jacobian_rank"] == 1


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace('base = "hd"', 'base = "nonesuch"'), "actuator.base"),
    (lambda t: t.replace('"mass.tau_g_r_c"', '"mass.colour"'), "actuator.fit"),
    (lambda t: t.replace('"mass.tau_g_r_c"', '"mass.tau_g_m_c"'), "actuator.fit"),
    (lambda t: t.replace("ratio = 30.0", "ratio = -30.0"), "points[0].ratio"),
])
def test_bad_fit_file(tmp_path, edit, field):
    hd = default_catalogue().technology("hd")
    f = write_fit(tmp_path, dict(hd.mass), dict(hd.inertia), ["mass.tau_g_r_c"], ("mass",))
    f.write_text(edit(f.read_text()))
    with pytest.raises(DataError) as exc:
        load_fit_file(f, default_catalogue())
    assert field in str(exc.value) and str(f) in str(exc.value)
