"""Benchmarks behind `taskspace bench ...`: library functions that return plain dicts.

Every benchmark measures its baseline in the same process, on the same inputs, and reports
ratios next to absolute figures (absolute timings on a shared 2-core machine vary by ±30 %).
"""
