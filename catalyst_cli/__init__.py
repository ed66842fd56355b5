"""catalyst: CATALYST training-data generation for GMM/GMR models of manipulator dynamics."""

__version__ = "0.1.0"
__all__ = ["Feedforward", "PPLM", "ParametricModel", "__version__"]


def __getattr__(name):  # lazy, so `import catalyst_cli` stays cheap for the CLI
    if name == "PPLM":
        from catalyst_cli.core.mixture.gmr import PPLM

        return PPLM
    if name == "Feedforward":
        from catalyst_cli.models.feedforward import Feedforward

        return Feedforward
    if name == "ParametricModel":  # the LS-parametric model of train.model=ls
        from catalyst_cli.models.ls import ParametricModel

        return ParametricModel
    raise AttributeError(name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
