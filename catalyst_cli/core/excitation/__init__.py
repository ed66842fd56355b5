"""Stage 2 (Algorithm 2): the Operating-Point-Centred Excitation Trajectory (OPCET) and its losses.

`optimize_opcet` minimises Eq. 8 under the hard limits; `losses` holds Eqs. 9-14; `targets`
the ill-centred targets and the Fig. 3(c) alignment measure. The names load lazily, so that the
config's settings type (`OpcetParams`) does not load the optimiser into every stage's key.
"""

__all__ = ["HarmonicBasis", "OpcetParams", "OpcetResult", "check_reach", "optimize_opcet"]


def __getattr__(name):
    if name == "HarmonicBasis":
        from catalyst_cli.core.excitation._basis import HarmonicBasis

        return HarmonicBasis
    if name == "check_reach":
        from catalyst_cli.core.excitation._limits import check_reach

        return check_reach
    if name == "OpcetParams":
        from catalyst_cli.core.excitation._params import OpcetParams

        return OpcetParams
    if name in ("OpcetResult", "optimize_opcet"):
        from catalyst_cli.core.excitation import optimise

        return getattr(optimise, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
