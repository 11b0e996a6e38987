"""calibrate trials: the paper's Fig. 6 form -> a recommended multiplier, exact binomial intervals."""

import json

import pytest

from gridwalk.calibrate.trials import Trial, clopper_pearson, fit_distance_model, summarise
from gridwalk.cli import main


def test_clopper_pearson_known_values():
    # k = 0 and k = n have closed forms: 1 - (a/2)^(1/n) and (a/2)^(1/n)
    lo, hi = clopper_pearson(5, 5)
    assert lo == pytest.approx(0.025 ** (1 / 5), abs=1e-9) and hi == 1.0  # 0.4782
    lo, hi = clopper_pearson(0, 5)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 5), abs=1e-9)  # 0.5218
    lo, hi = clopper_pearson(3, 10)  # tabulated: 0.0667, 0.6525
    assert (round(lo, 4), round(hi, 4)) == (0.0667, 0.6525)


def paper_shape(reached_at):
    return [Trial(m, str(t), reached_at(m, t)) for m in range(5, 11) for t in range(1, 6)]


def test_all_success_at_9_and_failures_below_recommends_9():
    s = summarise(paper_shape(lambda m, t: m == 9 or (m == 10 and t <= 3) or (m == 8 and t == 1)))
    assert s["recommended"] == 9
    assert s["recommended_row"]["interval"][0] == pytest.approx(0.4782, abs=1e-4)


def test_a_peak_in_the_middle_is_not_a_monotone_curve():
    # 7 and 8 fail short, 10 overshoots: the rate peaks at 9, which a logistic in m could not fit
    s = summarise(paper_shape(lambda m, t: m == 9 or (m == 8 and t <= 2)))
    rates = [r["rate"] for r in s["multipliers"]]
    assert rates.index(max(rates)) == 4 and rates[-1] < rates[4]


def test_distance_model_from_unsigned_errors():
    # error = 30 cm per call away from 9.1, plus a little scatter; success while under half a cell
    ts = [Trial(m, str(t), abs(30 * (m - 9.1)) < 22.75, abs(30 * (m - 9.1)) + 0.5 * (t % 3 - 1))
          for m in range(5, 11) for t in range(5)]
    d = fit_distance_model(ts)
    assert d.kind == "unsigned" and d.m0 == pytest.approx(9.1, abs=0.02) and d.slope_cm == pytest.approx(30, rel=0.02)
    s = summarise(ts)
    assert s["distance_model"]["best"] == 9 == s["recommended"]
    assert s["distance_model"]["success"]["9"] > 0.99 and s["distance_model"]["success"]["7"] < 0.01


def test_distance_model_from_signed_errors():
    ts = [Trial(m, "1", abs(20 * (m - 8.6)) < 22.75, 20 * (m - 8.6)) for m in range(5, 11)]
    d = fit_distance_model(ts)
    assert d.kind == "signed" and d.m0 == pytest.approx(8.6) and d.slope_cm == pytest.approx(20)


def test_cli(tmp_path, capsys):
    f = tmp_path / "fig6.csv"
    rows = ["multiplier,trial,reached"] + [f"{m},{t},{'yes' if m == 9 else 'no'}" for m in range(5, 11)
                                            for t in range(1, 6)]
    f.write_text("\n".join(rows) + "\n")
    assert main(["calibrate", "trials", str(f)]) == 0
    out = capsys.readouterr().out
    assert "recommended multiplier: 9" in out and "[48%, 100%]" in out
    assert main(["calibrate", "trials", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["recommended"] == 9


@pytest.mark.parametrize("text", ["", "multiplier,trial\n9,1\n", "multiplier,trial,reached\n9,1,maybe\n",
                                  "multiplier,trial,reached\nnine,1,yes\n", "multiplier,trial,reached\n",
                                  "multiplier,trial,reached,error_cm\n9,1,yes,nan\n", "multiplier,reached\n9\n"])
def test_bad_trials_files(tmp_path, capsys, text):
    f = tmp_path / "t.csv"
    f.write_text(text)
    assert main(["calibrate", "trials", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: trials") and err.count("\n") == 1
