"""Rough edges (issue 21, item 4): a Ctrl-C mid-sweep is one line and resumes, a ``--run-dir``
that is a file is one line, inputs too large or not finite are refused (naming file and column)
before anything is allocated, and piped tables are not truncated."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from support import ROOT, run_cli, stored
from test_cli_errors import one_line_error

# 4,000 cells: enough that a quiet machine is still mid-sweep when the signal lands (1,600 ended first)
CURVE = ["curve", "-u", "paper-3var-two-parents", "-l", "notears-linear", "--samples", "5:1000:5",
         "--datasets", "20", "-j", "2", "--no-report"]
CELLS = 4000


def test_ctrl_c_mid_curve_is_one_line_and_the_same_command_resumes(tmp_path):
    """SIGINT to the whole process group (as a terminal's Ctrl-C sends it, workers included) after
    the first stored cells: one line, exit 130, no worker traceback, no leaked semaphores."""
    run_dir = tmp_path / "run"
    args = [sys.executable, str(ROOT / "cli.py"), *CURVE, "--run-dir", str(run_dir)]
    # a background job (CI's shell) inherits SIGINT ignored; a terminal's Ctrl-C reaches a default one
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            start_new_session=True, env={**os.environ, "COLUMNS": "200"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while stored(run_dir) == 0 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    time.sleep(1)  # a leaked-semaphore warning comes from loky's resource tracker, after the exit
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "leaked" not in err, err
    lines = [line for line in err.splitlines() if not line.startswith("curve ")]  # progress lines
    assert len(lines) == 1, err
    match = re.fullmatch(rf"causalbench: interrupted: (\d+) cells stored \(of {CELLS}\) in .*run; "
                         r"rerun the same command to resume", lines[0])
    assert match, lines[0]
    assert 0 < int(match.group(1)) == stored(run_dir) < CELLS
    res = run_cli(*CURVE, "--run-dir", str(run_dir))
    assert res.returncode == 0, res.stderr
    assert stored(run_dir) == CELLS


@pytest.mark.parametrize("below", [False, True])
def test_a_run_dir_that_is_a_file_is_one_line(tmp_path, below):
    afile = tmp_path / "afile"
    afile.write_text("x")
    target = afile / "sub" if below else afile
    res = run_cli("curve", "-u", "paper-3var-two-parents", "-l", "empty", "--samples", "5",
                  "--datasets", "1", "--run-dir", str(target), "--no-report")
    line = one_line_error(res)
    assert f"--run-dir {target}" in line and ("is a file" if not below else f"lies below {afile}") in line
    assert afile.read_text() == "x"


# -- fit and data files: sized before they are read, every value error names file and column -----

def write_csv(path, columns: dict) -> str:
    pd.DataFrame(columns).to_csv(path, index=False)
    return str(path)


def test_fit_of_a_wide_file_is_refused_before_the_learner_allocates(tmp_path):
    """5 rows x 10,000 columns: within the table limit, but notears-linear's d x d work space is not."""
    wide = tmp_path / "wide.csv"
    pd.DataFrame(np.zeros((5, 10_000)), columns=[f"x{i}" for i in range(10_000)]).to_csv(wide, index=False)
    line = one_line_error(run_cli("fit", str(wide), "-l", "notears-linear"))
    assert f"{wide}: 10000 variables; notears-linear holds about 64 10000 x 10000 matrices" in line
    assert "it takes at most" in line


def test_fit_of_a_file_with_too_many_columns_is_refused_before_reading_it(tmp_path):
    wider = tmp_path / "wider.csv"
    wider.write_text(",".join(f"x{i}" for i in range(10_001)) + "\n" + ",".join("0" * 10_001) + "\n")
    line = one_line_error(run_cli("fit", str(wider), "-l", "empty"))
    assert line.endswith(f"{wider}: 10001 columns, more than the limit of 10000 variables")


def test_table_shape_counts_rows_without_parsing(tmp_path):
    """The size guard's count: the rows past the header, with or without a last line end."""
    from causalbench_sar import data

    for text, rows in (("a,b\n1,2\n3,4\n", 2), ("a,b\n1,2\n3,4", 2), ("a,b\n", 0), ("a,b", 0)):
        (tmp_path / "t.csv").write_text(text)
        assert data.table_shape(tmp_path / "t.csv", ["a", "b"]) == (rows, 2), text


def test_check_shape_refuses_more_cells_than_memory_holds(tmp_path):
    from causalbench_sar import data
    from causalbench_sar.errors import InputError

    rows = data.memory_limit() // (10 * data.BYTES_PER_CELL) + 1
    with pytest.raises(InputError, match=r"t\.csv: .* rows x 10 variables need about"):
        data.check_shape(tmp_path / "t.csv", rows, 10)


@pytest.mark.parametrize("values,needle", [
    ([1.0, 2.0, None, 4.0], "column 'b', row 3: nan; expected finite numbers"),
    ([1.0, "x", 3.0, 4.0], "column 'b', row 2: 'x' is not a number"),
    ([1e308, -1e308, 3.0, 1.0], "column 'b': values up to 1e+308 overflow float64 when squared; rescale the column"),
])
def test_a_bad_value_names_file_column_and_row(tmp_path, values, needle):
    path = write_csv(tmp_path / "d.csv", {"a": [1.0, 2.0, 3.0, 5.0], "b": values})
    line = one_line_error(run_cli("fit", path, "-l", "notears-linear"))
    assert line == f"causalbench: error: {path}: {needle}"


# -- universes, budgets ------------------------------------------------------------------------------

HIDDEN = """name = "w"
description = "x"
[[variables]]
name = "a"
kind = "binary"
hidden = true
[[variables]]
name = "b"
kind = "binary"
hidden = true
"""


def test_a_universe_whose_every_variable_is_hidden_is_refused(tmp_path):
    (tmp_path / "w.toml").write_text(HIDDEN)
    for args in (("universes", "validate", str(tmp_path / "w.toml")),
                 ("generate", str(tmp_path / "w.toml"), "-n", "5", "--out", str(tmp_path / "d.csv"))):
        line = one_line_error(run_cli(*args))
        assert "variables: every variable is hidden; a universe needs at least one observed variable" in line
    assert not (tmp_path / "d.csv").exists()


def test_a_categorical_of_a_hundred_million_levels_is_refused(tmp_path):
    (tmp_path / "w.toml").write_text('name = "w"\ndescription = "x"\n[[variables]]\nname = "a"\n'
                                     'kind = "categorical"\nlevels = 100000000\n')
    line = one_line_error(run_cli("universes", "validate", str(tmp_path / "w.toml")))
    assert "variables[0].levels: 100000000 levels, more than the limit of 10000" in line


@pytest.mark.parametrize("command", [["rl"], ["tie"]])
@pytest.mark.parametrize("budget", ["0", "-5"])
def test_a_training_budget_below_one_timestep_is_refused(tmp_path, command, budget):
    res = run_cli(*command, "--timesteps", budget, "--run-dir", str(tmp_path / "r"))
    assert one_line_error(res).endswith(f"--timesteps must be a positive integer, got {budget}")
    assert not (tmp_path / "r").exists()


# -- piped tables ------------------------------------------------------------------------------------

def test_active_s_table_piped_is_whole_at_any_terminal_width(tmp_path):
    """Off a terminal, at COLUMNS=80, every row of active's table is on one line, uncut."""
    res = subprocess.run([sys.executable, str(ROOT / "cli.py"), "active", "--pushes", "3", "--datasets", "2",
                          "--pool", "6", "--strategy", "random,info-gain", "--backend", "serial", "--no-report",
                          "--run-dir", str(tmp_path / "a")],
                         capture_output=True, text=True, cwd=ROOT, env={**os.environ, "COLUMNS": "80"}, timeout=600)
    assert res.returncode == 0, res.stderr
    rows = [line for line in res.stdout.splitlines() if line.startswith("│")]
    assert "…" not in res.stdout and len(rows) >= 2
    assert any("random" in row for row in rows) and any("info-gain" in row for row in rows)
    assert len({len(row) for row in rows}) == 1 and len(rows[0]) > 80  # one line a row, wider than the terminal


# -- reports at a glance (item 5) -------------------------------------------------------------------

def fig8_rows() -> pd.DataFrame:
    """Fig 8 results of two learners over nodes 2-4: ges reaches the target everywhere, its last
    interval open above; empty reaches it only at 2 nodes, with an unbounded interval."""
    rows = []
    for L, points in {"ges": [(2, 2, 2, 3), (3, 4, 3, 8), (4, 9, 6, np.inf)],
                      "empty": [(2, 1, 1, np.inf), (3, np.nan, np.nan, np.inf), (4, np.nan, np.nan, np.inf)]}.items():
        for value, n, lo, hi in points:
            rows.append(dict(universe="paper-scaling", param="nodes", value=value, learner=L, learner_params="{}",
                             metric="paper_precision", op=">=", target=0.75, n=n, ci_low=lo, ci_high=hi,
                             datasets=10, excluded=""))
    return pd.DataFrame(rows)


def test_fig8_marks_never_in_the_learner_s_colour_and_marker_with_an_arrow_not_a_capped_bar():
    from matplotlib.colors import to_rgba

    from causalbench_sar.report.figures import scale_figure
    from causalbench_sar.report.labels import palette

    top = 30.0
    fig = scale_figure(fig8_rows(), top)
    ax = fig.axes[0]
    colours = palette(["ges", "empty"])
    assert "paper-scaling" in fig._suptitle.get_text() and "nodes" in fig._suptitle.get_text()
    assert "paper_precision >= 0.75" in ax.get_title()
    never = [line for line in ax.lines if line.get_markerfacecolor() == "white" and len(line.get_ydata())]
    assert len(never) == 1 and list(never[0].get_ydata()) == [top, top]  # empty at 3 and 4 nodes
    assert to_rgba(never[0].get_markeredgecolor()) == to_rgba(colours["empty"])
    points = {line.get_marker(): to_rgba(line.get_color()) for line in ax.lines
              if line.get_marker() not in ("None", "_", "") and line.get_markerfacecolor() != "white"}
    assert len(points) == 2  # a marker per learner, and the never mark is its learner's
    assert points[never[0].get_marker()] == to_rgba(colours["empty"])
    arrows = [a for a in ax.texts if getattr(a, "arrow_patch", None) is not None]
    by_colour = sorted(to_rgba(a.arrow_patch.get_edgecolor())[:3] for a in arrows)
    # empty: its open interval at 2 nodes and its two nevers; ges: its open interval at 4 nodes
    assert len(arrows) == 4 and by_colour.count(to_rgba(colours["empty"])[:3]) == 3
    for bars in ax.collections:  # no error bar reaches the largest sampled n: beyond it is an arrow
        for segment in bars.get_segments():
            assert segment[:, 1].max() < top
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(t.startswith("arrow up: beyond the sampled n") for t in legend)


def test_every_report_png_names_its_universe_and_metric_in_its_own_title(tmp_path):
    from test_report import write_reproduction

    from causalbench_sar import report
    from causalbench_sar.report import figures

    index = report.write_report(write_reproduction(tmp_path / "d"), tmp_path / "out")
    text = index.read_text(encoding="utf-8")
    # every caption is above its image
    for block in re.findall(r"<figure>(.*?)</figure>", text, re.S):
        assert "<figcaption>" not in block or block.index("<figcaption>") < block.index("<img")
    summary = report.summary_table(report.collect(tmp_path / "d").curves, ["shd", "precision"])
    for U in dict.fromkeys(summary["U"]):
        fig = figures.curves_figure(summary, U, ["shd", "precision"])
        assert fig._suptitle.get_text().startswith(f"{U}: shd, precision")
    twin = figures.twin_figure(summary, list(dict.fromkeys(summary["U"])), "notears-lasso", "shd", "precision")
    assert "shd" in twin._suptitle.get_text() and "precision" in twin._suptitle.get_text()
    assert [ax.get_title() for ax in twin.axes if ax.get_title()] == list(dict.fromkeys(summary["U"]))
