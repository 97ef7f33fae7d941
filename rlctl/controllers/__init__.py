"""Controllers: the laws, the safeguards, the reference, the supervisor and the adapters
that put a grid or a network behind the same keys (names resolve in ``rlctl.policies``)."""
