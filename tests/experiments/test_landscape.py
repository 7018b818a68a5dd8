"""Fig. 1 is its own experiment (`bps landscape`), not part of reading run folders."""

import pytest

from bps.cli import main


@pytest.mark.slow
def test_landscape_figure(tmp_path, capsys):
    assert main(["landscape", "--out", str(tmp_path / "fig1.png")]) == 0
    assert (tmp_path / "fig1.png").read_bytes()[:4] == b"\x89PNG"
    assert "wrote" in capsys.readouterr().out
