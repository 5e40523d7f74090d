"""`taskspace report`: a markdown report of a training run, with PNG figures next to it.

    result = write_report(run_dir)                # RUN/report.md + RUN/report-figures/*.png

`write_report` is imported on first use (it pulls in matplotlib, torch and PyBullet).
"""

__all__ = ["ReportResult", "write_report"]


def __getattr__(name: str):
    if name in __all__:
        from tscli.report import build

        return getattr(build, name)
    raise AttributeError(f"module 'tscli.report' has no attribute {name!r}")
