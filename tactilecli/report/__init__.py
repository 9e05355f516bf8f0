"""Reports: the paper's tables and figures from the JSON results the other stages wrote.

``build_report(inputs, out, *, fmt="html") -> Path`` writes ``OUT/index.html`` (or ``index.md``),
``OUT/figures/*.png`` and ``OUT/tables/*.{md,csv}``. ``run_demo`` runs the whole representation
pipeline on the small synthetic benchmark and ends with a report.
"""

from tactilecli.report.builder import FORMATS, ReportResult, build_report, build_report_detailed
from tactilecli.report.demo import DemoResult, run_demo

__all__ = ["DemoResult", "FORMATS", "ReportResult", "build_report", "build_report_detailed", "run_demo"]
