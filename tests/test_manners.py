"""Output manners (docs/cli.md, "Messages"): progress bars only on a terminal, paths in
messages as the user typed them, outputs that explain their own surprises."""
from __future__ import annotations

import io
import os

from validation import compare
from validation.output.progress import Progress

from conftest import ROOT


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_is_a_bar_on_a_terminal_and_lines_elsewhere():
    tty, pipe = _Terminal(), io.StringIO()
    for stream in (tty, pipe):
        p = Progress(20, "cases", "case", stream=stream, mininterval=0)
        for k in range(20):
            p.update(1)
            p.set_postfix({"failed": k})               # sweep's form (a dict)
            if k % 10 == 9:
                p.line(f"case {k}")
        p.close()
    assert "\r" in tty.getvalue()                      # tqdm redraws its bar
    text = pipe.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    # a line per tenth (10) and one per named unit (2), nothing else
    assert len(lines) == 12 and lines[-2].startswith("cases: 20/20 (100 %)"), lines
    assert sum(line.startswith("cases: case ") for line in lines) == 2


def test_progress_quiet_prints_nothing():
    for stream in (_Terminal(), io.StringIO()):
        p = Progress(5, "x", stream=stream, enabled=False)
        p.update(5)
        p.line("done")
        p.close()
        assert stream.getvalue() == ""


def test_hydro_timedomain_progress_into_a_pipe_is_lines(capsys):
    """run_check's progress with stderr not a terminal (pytest's capture): one line per
    finished run, no carriage return."""
    from validation import hydro_timedomain as htd

    htd.run_check(ROOT / "models" / "paper_4body_bem.toml", periods=(4.0,), dt=0.01, jobs=1,
                  progress=True, from_rest=None, decays=False, dt_check=None)
    err = capsys.readouterr().err
    assert "\r" not in err
    runs = [line for line in err.splitlines() if line.startswith("time-domain runs")]
    assert len(runs) == 1 and "[1/1] RAO T = 4 s, dt = 0.01 s" in runs[0], err


def test_model_and_scenario_paths_in_messages_are_as_typed(tmp_path, monkeypatch, capsys):
    """A bad key in a relative model path and in a relative scenario path: both messages
    start with the path as typed (the scenario's was made absolute); absolute stays absolute."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    model = (ROOT / "models" / "paper_4body.toml").read_text()
    assert "\nmass = 27000.0" in model
    (tmp_path / "sub" / "m.toml").write_text(model.replace("\nmass = 27000.0", "\nmasss = 27000.0", 1))
    (tmp_path / "sub" / "s.toml").write_text('name = "x"\nt_end = 0.2\nfoo = 1\n')
    rel_m, rel_s = os.path.join("sub", "m.toml"), os.path.join("sub", "s.toml")
    assert compare.main(["--model", rel_m, "--engines", "hmm"]) == 2
    assert compare.main(["--scenario", rel_s, "--engines", "hmm"]) == 2
    assert compare.main(["--scenario", str(tmp_path / rel_s), "--engines", "hmm"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3, err
    assert err[0].startswith(f"error: {rel_m}: body[0]: unknown key 'masss'"), err[0]
    assert err[1].startswith(f"error: {rel_s}: unknown key 'foo'"), err[1]
    assert err[2].startswith(f"error: {tmp_path / rel_s}: unknown key 'foo'"), err[2]


def _truncation(ratio, err_half=1e-6, reference_error=None):
    from validation.integration import QuantityError, Truncation

    q = {"heave": QuantityError(err=ratio * err_half, err_half=err_half, ratio=ratio,
                                max_abs=0.0, max_abs_half=0.0),
         "roll": QuantityError(err=1e-9, err_half=1e-10, ratio=10.0, max_abs=0.0,
                               max_abs_half=0.0)}
    return Truncation(scenario="s", engine="hmm", dt=0.005, family="static", quantities=q,
                      rows=10, reference_error=reference_error or {})


def test_integration_explains_a_ratio_away_from_16():
    """validation.integration's one-line note: a ratio below 12 where the loads are not
    smooth, a ratio bounded by the reference's own error, none in the fourth-order band."""
    from validation.integration import ratio_note

    assert ratio_note(_truncation(15.9)) is None
    low = ratio_note(_truncation(9.8))
    assert "ratio 9.8, not 16" in low and "are not" in low
    assert "where the loads are smooth" in low and "Convergence check" in low
    assert "\n" not in low
    bounded = ratio_note(_truncation(1.1, err_half=2e-9, reference_error={"heave": 1e-9}))
    assert "bounded by the reference" in bounded and "heave" in bounded
    assert "above 16" in ratio_note(_truncation(37.0))


def test_hydro_prints_the_asymmetry_of_a_inf_and_what_the_time_domain_keeps():
    """The shipped database's A∞: sway–roll −2954.0 against −2825.3, 0.92 % of
    sqrt(A_sway A_roll) (docs/hydro.md: 0.9 %); the time domain's A∞ (cummins: the symmetric
    part) has their mean."""
    import numpy as np

    from hmm_core.hydrodynamics.database import load_hydro
    from validation.hydro import a_inf_asymmetry

    A = load_hydro(ROOT / "models" / "paper_4body.hydro.nc").A_inf
    line = a_inf_asymmetry(A)
    assert "\n" not in line
    assert "sway–roll entries -2954.0 and -2825.3 differ by 0.92 % of sqrt(A_sway A_roll)" in line
    sym = 0.5 * (A + A.T)
    assert f"their mean {sym[0, 2]:.1f}" in line and "-2889.7" in line
    assert a_inf_asymmetry(sym).startswith("A_inf is symmetric")
    B = sym.copy()
    B[1, 2] += 0.05 * np.sqrt(B[1, 1] * B[2, 2])         # heave–roll now the larger one
    assert "heave–roll entries" in a_inf_asymmetry(B) and "5 % of" in a_inf_asymmetry(B)
