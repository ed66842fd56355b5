"""One module per command; each declares what it reads and how it builds."""

from catalyst_cli.stages.base import Stage


def _registry() -> dict[str, Stage]:
    from catalyst_cli.stages import (collect, diagnose, evaluate, models, stage1, stage2, table,
                                     train)

    return {s.STAGE.name: s.STAGE for s in (stage1, stage2, collect, train, evaluate, diagnose,
                                            table, models)}


STAGES: dict[str, Stage] = _registry()
