"""The kinematic report (python -m pkm_tools.kinematic_report) covers all four configurations."""
from pkm_tools import kinematic_report as report


def test_report_lists_every_configuration_and_measure(capsys):
    assert report.main([]) == 0
    out = capsys.readouterr().out
    for name in ("3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr"):
        assert f"== {name}:" in out
    assert out.count("det(A)/(l3^3 h)") == 16 and out.count("singular values of J") == 16
    # the paper path's 3RRR end points (docs/model.md): -1.39 at the start, +0.15 at the end
    first = out.split("== prrr_2rrr")[0]
    assert "-1.3933" in first and "+0.1485" in first


def test_report_rejects_unknown_robot(capsys):
    assert report.main(["4prrr"]) == 2
    assert "valid" in capsys.readouterr().err
