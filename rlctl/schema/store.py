"""Register every schema in Hydra's ConfigStore: the one place, called once by the CLI.

A YAML file's ``defaults: [<group>_schema, _self_]`` types it against these dataclasses.
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from rlctl.schema import analysis, certify, control, env, reproduce, stress, supervisor, train
from rlctl.schema import eval as evaluation
from rlctl.schema.grid import GridSpec
from rlctl.sim.scenario import ScenarioSpec

APPS = {
    "eval_schema": evaluation.EvalConfig,
    "train_schema": train.TrainConfig,
    "analyze_schema": analysis.AnalyzeConfig,
    "discretize_schema": analysis.DiscretizeConfig,
    "export_c_schema": analysis.ExportCConfig,
    "reproduce_schema": reproduce.ReproduceConfig,
    "certify_schema": certify.CertifyConfig,
    "stress_schema": stress.StressConfig,
}
GROUPS = {
    "variant": train.VariantSpec,
    "model": train.ModelSpec,
    "collector": train.CollectorSpec,
    "replay_buffer": train.ReplayBufferSpec,
    "optim": train.OptimSpec,
    "logger": train.LoggerSpec,
    "train_eval": train.TrainEvalSpec,
    "env": env.EnvSpec,
    "reward": env.RewardSpec,
    "control": control.ControlSpec,
    "safeguards": control.SafeguardSpec,
    "scenario": ScenarioSpec,
    "grid_spec": GridSpec,
    "supervisor": supervisor.SupervisorSpec,
    "checks": analysis.ChecksSpec,
}


def register_schemas() -> None:
    """Idempotent: storing the same nodes again replaces them."""
    cs = ConfigStore.instance()
    for name, node in APPS.items():
        cs.store(name=name, node=node)
    for group, node in GROUPS.items():
        cs.store(group=group, name=f"{group}_schema", node=node)
    for name, node in train.ALGO_SPECS.items():
        cs.store(group="algo", name=f"{name}_schema", node=node)
