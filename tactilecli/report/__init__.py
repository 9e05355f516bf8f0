"""Reports: the paper's tables and figures from the JSON results the other stages wrote.

``build_report(inputs, out, *, fmt="html") -> Path`` writes ``OUT/index.html`` (or ``index.md``),
``OUT/figures/*.png`` and ``OUT/tables/*.{md,csv}``. The demo chain that ends with a report is
:func:`tactilecli.pipeline.run_demo`.
"""

from tactilecli.report.builder import FORMATS, ReportResult, build_report, build_report_detailed

__all__ = ["FORMATS", "ReportResult", "build_report", "build_report_detailed"]
