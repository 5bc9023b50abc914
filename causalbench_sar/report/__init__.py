"""HTML/PNG reports of a run: the key findings first (at most ten lines), one explanation of the
terms, then learners against baselines, curves with CI bands, the paper's twin-axis view, samples
to target, the variable-count plot (Fig 8), the comparison with the paper, the artefact checks
(sortability), runtime and metadata; long tables and the metadata sit in collapsed sections.

A report is one ``index.html`` that opens offline: every figure is a PNG written next to it and
also embedded as a base64 data URI, the CSS is inline, and every piece of text is HTML-escaped.

Numbers come from ``curves.summarise`` (per universe, learner and n: the mean over dataset
replicates and a 95% CI, ``stats.mean_interval``), ``curves.first_reaching`` and
``curves.stable_from`` (samples-to-target and stable points) and ``curves.samples_to_target``
(Fig 8). "Beats" is ``beats.verdicts`` on the per-dataset scores (``reading.dataset_table``): the
learner's score minus the baseline's on the same datasets, with an interval that excludes 0 at a
familywise 95% per curve (Bonferroni over its n).

Modules, by concern: ``page`` (the HTML template, shared with the RL report, and the count of
visible words), ``labels`` (names, baselines, metric groups), ``reading`` (a run's rows and
summaries), ``tables`` (learners against baselines, samples to target), ``figures``, ``paper``
(the paper's numbers beside ours), ``findings`` (the key findings and the one explanation of
the terms), ``diagnostics`` (sortability, runtime and metadata sections), ``diff`` (a fit's learned
graph beside the truth) and ``discovery`` (the other sections and ``write_report``). The names below are the
package's interface. Its two siblings, each imported on its own: ``tie`` (the RL collections'
report, ``report.tie.write_report``; it loads the RL stack) and ``active`` (an active run's
pushes needed and report, ``report.active.write_report``).
"""
from __future__ import annotations

from .findings import CI_NOTE, MAX_FINDINGS, key_findings, reading_guide
from .labels import (BASELINE_STYLE, BASELINES, CURVE_METRICS, METRIC_WHAT, PAPER_FIGURES, SORTABILITY,
                     SORTABILITY_WARN, SUMMARY_METRICS, is_baseline, label, learner_order)
from .page import (CSS, DPI, STYLE, details, embed, esc, figure, fmt, img, page, paragraphs, png_uri, ranges, slug,
                   table, visible_words)
from .paper import EMPTY_COLUMN, PAPER_DISCOVERY, STABLE_SLACK, paper_comparison, paper_dict
from .reading import (Runs, collect, dataset_table, scale_table, sortability_table, sortability_warnings,
                      sortnregress_rows, standardization, summary_table)
from .discovery import write_report
from .tables import (EMPTY_WHY, LEFT_OUT, STABLE_TOL, TARGET, baseline_table, empty_notes,
                     left_out, targets_tables, versus_every_baseline)

__all__ = ["BASELINES", "BASELINE_STYLE", "CI_NOTE", "CSS", "CURVE_METRICS", "DPI", "EMPTY_COLUMN", "EMPTY_WHY",
           "LEFT_OUT", "MAX_FINDINGS", "METRIC_WHAT", "PAPER_DISCOVERY", "PAPER_FIGURES", "Runs", "SORTABILITY",
           "SORTABILITY_WARN", "STABLE_SLACK", "STABLE_TOL", "STYLE", "SUMMARY_METRICS", "TARGET", "baseline_table",
           "collect", "dataset_table", "details", "embed", "empty_notes", "esc", "figure", "fmt", "img",
           "is_baseline", "key_findings", "label", "learner_order", "left_out", "page", "paper_comparison",
           "paper_dict", "paragraphs", "png_uri", "ranges", "reading_guide", "scale_table", "slug",
           "sortability_table", "sortability_warnings", "sortnregress_rows", "standardization", "summary_table",
           "table", "targets_tables", "versus_every_baseline", "visible_words", "write_report"]
