"""Evaluated episodes as rerun recordings and report figures.

``episode`` logs one episode (map, series and events parts) into an open stream;
``eval_recording`` writes ``eval.rrd`` with its blueprint; ``plots`` draws the PNGs.
Everything arrives as data (traces, zone outlines): this package knows no controller.
"""
