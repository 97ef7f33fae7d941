"""Hydra search-path plugin: ``rlctl`` apps also find ``experiments/`` configs.

``rlctl train experiment=NAME`` resolves ``experiments/experiment/NAME.yaml`` from the
current directory or the repository checkout, in any Hydra entry point that composes the
``rlctl`` config tree (the CLI, the compose API in tests and benchmarks, multirun jobs).
"""

from __future__ import annotations

from pathlib import Path

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin

REPO_EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


def _is_rlctl_tree(path: str | None) -> bool:
    return bool(path) and (path.rstrip("/").endswith("rlctl/conf") or path == "rlctl.conf")


class RlctlExperimentsSearchPath(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        if not any(_is_rlctl_tree(element.path) for element in search_path.get_path()):
            return
        dirs = [p for p in (Path.cwd() / "experiments", REPO_EXPERIMENTS) if p.is_dir()]
        for directory in dict.fromkeys(p.resolve() for p in dirs):
            search_path.append(provider="rlctl-experiments", path=f"file://{directory}")
