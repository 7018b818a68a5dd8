"""The GP over returns: kernel, mean functions, fitting, gradient posterior (float64 numpy)."""

from bps.gp.fit import HyperparameterBounds, Hyperparameters, fit_hyperparameters
from bps.gp.means import ConstantMean, MeanFunction, ZeroMean
from bps.gp.model import Ascent, GradientGP, GradientPosterior

__all__ = ["Ascent", "ConstantMean", "GradientGP", "GradientPosterior", "HyperparameterBounds",
           "Hyperparameters", "MeanFunction", "ZeroMean", "fit_hyperparameters"]
