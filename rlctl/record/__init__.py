"""Recordings of evaluation runs: rerun ``.rrd`` files and report figures."""
