"""Controllers: baselines, safeguards and the name registry."""
