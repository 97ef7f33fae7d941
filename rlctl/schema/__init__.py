"""Typed configs: one dataclass per YAML group, and the value checks Hydra cannot do.

The dataclasses hold every default (the YAML files only select a group, and state a value
only where an option differs from the dataclass). Hydra rejects unknown keys and wrong types
against them; ``validate_*`` rejects values outside the domain where the physics and the
safeguard guarantees hold, raising ``ConfigError`` with the key, the value and what is
allowed. Pure data: nothing here imports above ``rlctl.sim``.
"""
