"""Commands over the whole stack: ``reproduce`` (every paper table), ``view``, sweeps."""
