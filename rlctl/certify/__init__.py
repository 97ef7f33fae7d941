"""``rlctl certify``: sound bounds of a trained network over boxes of situations.

Modules, bottom up: ``network`` (the actor as plain weights), ``bounds`` (interval and
CROWN bound propagation), ``boxes`` (physical boxes and their observations), ``subject``
(the policy's commands and their bounds), ``properties`` (what is proven), ``refine``
(bisection and counterexample search), ``reach`` (closed-loop reachability), ``report``
and ``job``. See docs/methods.md, "Certified bounds".
"""
