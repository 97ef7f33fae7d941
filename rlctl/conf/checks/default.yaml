# Thresholds of the consistency checks (rlctl analyze): rlctl/schema/analysis.py (ChecksSpec).
defaults: [checks_schema, _self_]
