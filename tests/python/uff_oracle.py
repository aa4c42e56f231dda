"""Independent UFF oracle for crates/carvib-analysis/tests/uff.rs (pyuff).

  python3 uff_oracle.py write DIR    -> DIR/<case>.uff written by pyuff + DIR/<case>.json (what was written)
  python3 uff_oracle.py check FILE EXPECTED.json  -> pyuff reads FILE (written by carvib) and compares
"""
import json
import sys

import numpy as np
import pyuff


def cases():
    f = np.linspace(0.5, 100.0, 200)
    w = 2 * np.pi * f
    h = 1.0 / (-(w**2) + 2j * 0.02 * 60 * w + 60**2) * (-(w**2))  # accelerance-like
    h2 = -0.5 * h + 1e-3j
    fu = np.array([1.0, 1.5, 2.5, 4.0, 7.0, 11.0, 20.0, 33.0])
    hu = np.exp(1j * fu / 5.0) * (1 + fu)
    out = {}
    # name: (datasets, force_double)
    out["complex_double_even"] = ([dict(id1="body_front_right", rsp_node=101, rsp_dir=-3, ref_node=1, ref_dir=3,
                                        data=h, x=f, abscissa_spacing=1, ordinate_axis_units_lab="g",
                                        orddenom_axis_units_lab="N", ordinate_spec_data_type=12,
                                        orddenom_spec_data_type=13),
                                   dict(id1="hub_fr", rsp_node=201, rsp_dir=3, ref_node=1, ref_dir=3,
                                        data=h2, x=f, abscissa_spacing=1, ordinate_axis_units_lab="g",
                                        orddenom_axis_units_lab="N", ordinate_spec_data_type=12,
                                        orddenom_spec_data_type=13)], True)
    out["complex_single_even"] = ([dict(id1="single", rsp_node=5, rsp_dir=2, ref_node=1, ref_dir=-3, data=h, x=f,
                                        abscissa_spacing=1, ord_data_type=5, ordinate_axis_units_lab="m/s^2",
                                        orddenom_axis_units_lab="N")], False)
    out["real_double_uneven"] = ([dict(id1="real_uneven", rsp_node=7, rsp_dir=1, ref_node=1, ref_dir=3,
                                       data=hu.real.copy(), x=fu, abscissa_spacing=0,
                                       ordinate_axis_units_lab="m/s", orddenom_axis_units_lab="N")], True)
    out["complex_double_uneven"] = ([dict(id1="complex_uneven", rsp_node=8, rsp_dir=-1, ref_node=1, ref_dir=3,
                                          data=hu, x=fu, abscissa_spacing=0,
                                          ordinate_axis_units_lab="mm", orddenom_axis_units_lab="N")], True)
    out["real_single_uneven"] = ([dict(id1="real_single_uneven", rsp_node=9, rsp_dir=3, ref_node=1, ref_dir=3,
                                       data=hu.real.copy(), x=fu, abscissa_spacing=0, ord_data_type=2)], False)
    out["binary_complex_double"] = ([dict(id1="bin", rsp_node=11, rsp_dir=-3, ref_node=1, ref_dir=3, data=h, x=f,
                                          abscissa_spacing=1, binary=1, ordinate_axis_units_lab="g",
                                          orddenom_axis_units_lab="N")], True)
    out["binary_real_double_uneven"] = ([dict(id1="bin_real", rsp_node=12, rsp_dir=3, ref_node=1, ref_dir=3,
                                              data=hu.imag.copy(), x=fu, abscissa_spacing=0, binary=1)], True)
    return out


def write(d):
    import os
    for name, (sets, fd) in cases().items():
        path = os.path.join(d, name + ".uff")
        if os.path.exists(path):
            os.remove(path)
        u = pyuff.UFF(path)
        full = []
        if name == "complex_double_even":
            full.append(pyuff.prepare_151(model_name="carvib oracle", description="pyuff", db_app="pyuff",
                                          date_db_created="16-Dec-26", time_db_created="12:00:00",
                                          version_db1=1, version_db2=0, file_type=0,
                                          date_db_saved="16-Dec-26", time_db_saved="12:00:00",
                                          program="pyuff", date_db_written="16-Dec-26",
                                          time_db_written="12:00:00", return_full_dict=True))
            full.append(pyuff.prepare_164(units_code=1, units_description="SI units", temp_mode=1,
                                          length=1.0, force=1.0, temp=1.0, temp_offset=273.15,
                                          return_full_dict=True))
        for s in sets:
            s = dict(s)
            s.setdefault("binary", 0)
            s.setdefault("orddenom_spec_data_type", 13)
            s.setdefault("ordinate_spec_data_type", 12)
            s.update(type=58, func_type=4, id2="NONE", id3="NONE", id4="NONE", id5="NONE",
                     rsp_ent_name="NONE", ref_ent_name="NONE", load_case_id=0, ver_num=0, func_id=0)
            full.append(s)
        u.write_sets(full, mode="add", force_double=fd)  # "overwrite" loses a first 58b header (pyuff 2.5)
        exp = []
        for s in sets:
            data = np.asarray(s["data"])
            exp.append(dict(name=s["id1"], rsp_node=s["rsp_node"], rsp_dir=s["rsp_dir"], ref_node=s["ref_node"],
                            ref_dir=s["ref_dir"], x=[float(v) for v in s["x"]],
                            re=[float(v) for v in np.real(data)], im=[float(v) for v in np.imag(data)],
                            complex=bool(np.iscomplexobj(data)), double=fd, binary=bool(s.get("binary", 0)),
                            even=bool(s["abscissa_spacing"]),
                            unit=s.get("ordinate_axis_units_lab", "NONE"),
                            denom_unit=s.get("orddenom_axis_units_lab", "NONE")))
        with open(os.path.join(d, name + ".json"), "w") as fh:
            json.dump(exp, fh)


def check(path, expected):
    exp = json.load(open(expected))
    sets = [s for s in pyuff.UFF(path).read_sets() if s["type"] == 58] if len(exp) > 1 else [pyuff.UFF(path).read_sets()]
    sets = [s for s in (sets if isinstance(sets, list) else [sets])]
    flat = []
    for s in sets:
        flat.extend(s if isinstance(s, list) else [s])
    assert len(flat) == len(exp), f"{len(flat)} datasets, expected {len(exp)}"
    for s, e in zip(flat, exp):
        rtol = 1e-10 if e["double"] and not e["binary"] else (0 if e["binary"] and e["double"] else 2e-5)
        x = np.asarray(s["x"], float)
        d = np.asarray(s["data"])
        assert s["id1"].strip() == e["name"], (s["id1"], e["name"])
        for k in ["rsp_node", "rsp_dir", "ref_node", "ref_dir"]:
            assert int(s[k]) == e[k], (k, s[k], e[k])
        assert len(x) == len(e["x"]), (len(x), len(e["x"]))
        # even abscissa: pyuff rebuilds it from min and increment written as E13.5
        xt = 1e-5 if e["even"] else rtol
        np.testing.assert_allclose(x, e["x"], rtol=xt, atol=1e-300)
        np.testing.assert_allclose(np.real(d), e["re"], rtol=rtol, atol=rtol * max(1e-300, np.max(np.abs(e["re"]))))
        if e["complex"]:
            np.testing.assert_allclose(np.imag(d), e["im"], rtol=rtol, atol=rtol * max(1e-300, np.max(np.abs(e["im"]))))
        assert s["ordinate_axis_units_lab"].strip() == e["unit"], (s["ordinate_axis_units_lab"], e["unit"])
        assert s["orddenom_axis_units_lab"].strip() == e["denom_unit"]
        assert int(s["binary"]) == int(e["binary"])
    print(f"pyuff read {path}: {len(flat)} datasets as expected")


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2])
    else:
        check(sys.argv[2], sys.argv[3])
