# Collection: defaults in rlctl/schema/train.py (CollectorSpec); workers > 1 = processes.
defaults: [collector_schema, _self_]
