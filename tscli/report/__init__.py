"""`taskspace report`: a markdown report of a training run, with PNG figures next to it.

    result = write_report(run_dir)                # RUN/report.md + RUN/report-figures/*.png
"""

from tscli.report.build import ReportResult, write_report

__all__ = ["ReportResult", "write_report"]
