"""Bad input to `diagnose` and `synth` exits 2 naming the field, before any solver runs."""

import subprocess
import sys
from pathlib import Path

import pytest

PEAKS = Path(__file__).resolve().parent.parent / "reference" / "measured" / "fig9_physical_peaks.csv"


def tomatodem(*args):
    return subprocess.run([sys.executable, "-c", "from tomatodem.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("content,field", [
    (None, "measured"),                                             # no such file
    ("time_s,load\n0,1\n", "measured"),                             # no force_N column
    ("peak,force_N,time_s\nthird,1,1\n", "measured"),               # unknown peak
    ("time_s,force_N\n" + "".join(f"{9 - i},1\n" for i in range(10)), "measured"),  # time runs backwards
])
def test_diagnose_refuses_bad_measured_data(tmp_path, content, field):
    path = tmp_path / "m.csv"
    if content is not None:
        path.write_text(content)
    res = tomatodem("diagnose", "--case", "paper-enhanced", "--measured", path, "--store", tmp_path / "store")
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith(f"error: {field}")
    assert not (tmp_path / "store").exists()


def test_diagnose_refuses_a_non_positive_peak_uncertainty(tmp_path):
    res = tomatodem("diagnose", "--case", "paper-enhanced", "--measured", PEAKS, "--peak-time-sd", "0",
                    "--store", tmp_path / "store")
    assert res.returncode == 2 and "peak-time-sd" in res.stderr


@pytest.mark.parametrize("effect,field", [("anisotropy=-1", "effects.anisotropy.axial_ratio"),
                                          ("compliance.mass=3", "effects.compliance"),
                                          ("void_pith=big", "effects.void_pith.void_radius_m")])
def test_synth_refuses_bad_effects(tmp_path, effect, field):
    res = tomatodem("synth", "--case", "paper-enhanced", "--effect", effect, "--out", tmp_path / "x.csv",
                    "--store", tmp_path / "store")
    assert res.returncode == 2 and res.stderr.startswith(f"error: {field}"), res.stderr
    assert not (tmp_path / "store").exists()


def test_diagnose_refuses_an_unknown_recalibration_response(tmp_path):
    res = tomatodem("diagnose", "--case", "paper-enhanced", "--measured", PEAKS, "--recalibrate-on", "work_J",
                    "--store", tmp_path / "store")
    assert res.returncode == 2 and "--recalibrate-on" in res.stderr
    assert "max_force_N" in res.stderr and "first_peak_force_N" in res.stderr
    assert not (tmp_path / "store").exists()


def test_the_diagnosis_refuses_an_unknown_recalibration_response_before_any_run(tmp_path):
    from tomatodem.case import load_case
    from tomatodem.diagnosis.core import Simulator, diagnose
    from tomatodem.diagnosis.measured import load_measured
    from tomatodem.errors import CaseError

    case = load_case("paper-enhanced")
    with pytest.raises(CaseError) as err:
        diagnose(case, load_measured(PEAKS, case.test.speed_m_s), Simulator(tmp_path / "store"), recalibrate_on="work_J")
    assert err.value.field == "recalibrate-on" and "max_force_N" in str(err.value)
    assert not (tmp_path / "store").exists()
