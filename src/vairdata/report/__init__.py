"""vairdata.report: an HTML report with figures from a run directory.

>>> from vairdata.report import write_report
>>> path = write_report("run1")          # run1/report/report.html, figures as PNG  # doctest: +SKIP
"""

from vairdata.report.build import write_report
from vairdata.report.data import RunData, load_run

__all__ = ["RunData", "load_run", "write_report"]
