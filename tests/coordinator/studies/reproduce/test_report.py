"""The reproduction report: every claim of every paper in markdown and JSON, figures linked."""

import json

from coordinator.studies.reproduce.claims import Claim
from coordinator.studies.reproduce.report import write_report


def test_write_report_lists_claims_and_marks_quick_runs(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "p1_fig1.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    claims = [Claim("p1", "Fig. 1", "a | b", "43 cm", "42 cm", True, "close"),
              Claim("p1", "Fig. 2", "c", "qualitative", "no", False, "because")]
    md, js = write_report({"p1": claims}, tmp_path, quick=True, command="vlpnet reproduce --quick")
    text = md.read_text()
    assert "QUICK RUN" in text and "1 of 2 claims hold" in text
    assert "a \\| b" in text and "**no**" in text and "(figures/p1_fig1.png)" in text
    payload = json.loads(js.read_text())
    assert payload["quick"] is True
    assert [c["figure"] for c in payload["papers"]["p1"]] == ["Fig. 1", "Fig. 2"]
