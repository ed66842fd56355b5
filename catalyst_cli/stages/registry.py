"""The stages the pipeline engine runs, by name."""

from catalyst_cli.pipeline.base import Stage
from catalyst_cli.stages import (collect, diagnose, evaluate, models_table, regimes, stage1,
                                 stage2, table, train)

STAGES: dict[str, Stage] = {
    s.STAGE.name: s.STAGE
    for s in (stage1, stage2, collect, train, evaluate, diagnose, table, models_table, regimes)}
