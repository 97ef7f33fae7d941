"""Writing results: atomic files, figures and rerun recordings, each done in one place.

Every file the tool writes goes through ``atomic_path`` so that a reader (or an interrupted
run) never sees half a file. Imports nothing else of rlctl.
"""
