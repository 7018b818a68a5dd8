"""Acquisition functions over the gradient posterior, and their optimization."""

from bps.acquisition.gradient_information import GIBOAcquisition, MPDAcquisition
from bps.acquisition.optimize import maximize_in_box

__all__ = ["GIBOAcquisition", "MPDAcquisition", "maximize_in_box"]
