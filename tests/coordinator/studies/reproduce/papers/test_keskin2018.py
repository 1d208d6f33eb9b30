"""Keskin 2018 Ch. 5 reproduction: every claim of thesis Sec. 5.5 is reported, with Figs. 5.3-5.8 as PNGs."""

import json
import subprocess
import sys

import pytest

from coordinator.cli.main import main
from coordinator.studies.reproduce.papers import PAPERS, keskin2018

# thesis Sec. 5.5, one row per claim
THESIS_CLAIMS = ["Fig. 5.3", "Fig. 5.4", "Fig. 5.5", "Fig. 5.5", "Fig. 5.5", "Fig. 5.5", "Fig. 5.6", "Fig. 5.7", "Fig. 5.8"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _check_report(out):
    payload = json.loads((out / "reproduction.json").read_text())
    claims = payload["papers"]["keskin2018-ch5"]
    assert [c["figure"] for c in claims] == THESIS_CLAIMS
    assert all(c["vlpnet_value"] and c["reason"] and isinstance(c["holds"], bool) for c in claims)
    text = (out / "reproduction.md").read_text()
    for n in range(3, 9):
        figure = out / "figures" / f"keskin2018-ch5_fig5_{n}.png"
        assert figure.read_bytes()[:8] == PNG_SIGNATURE
        assert f"(figures/{figure.name})" in text
    return payload


def test_papers_registry_holds_keskin2018():
    assert PAPERS["keskin2018-ch5"] is keskin2018


def test_reproduce_tiny_run_reports_every_thesis_claim(repo_root, tmp_path, monkeypatch):
    text = (repo_root / "scenarios" / "keskin2018.toml").read_text().replace("max_iterations = 1000", "max_iterations = 60")
    (tmp_path / "fast.toml").write_text(text)
    monkeypatch.setattr(keskin2018, "_SCENARIO", tmp_path / "fast.toml")
    monkeypatch.setattr(keskin2018, "QUICK", keskin2018.Settings(
        powers_w=(0.1, 1.0, 10.0), trials=3, mle_starts_gaussian=1, mle_starts_exponential=1, residual_trials=3))
    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    payload = _check_report(out)
    assert payload["quick"] is True
    assert "QUICK RUN" in (out / "reproduction.md").read_text()


def test_reproduce_bad_paper_exits_2(tmp_path, capsys):
    assert main(["reproduce", "--paper", "nope", "--out", str(tmp_path)]) == 2
    assert "nope" in capsys.readouterr().err


def test_reproduce_quick_cli_writes_the_full_report(repo_root, tmp_path):
    """`vlpnet reproduce --quick` in CI: ~80 s for all three papers on this machine."""
    out = tmp_path / "quick"
    done = subprocess.run([sys.executable, "-m", "coordinator.cli.main", "reproduce", "--quick", "--out", str(out)],
                          cwd=repo_root, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    _check_report(out)
