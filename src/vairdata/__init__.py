"""vairdata: virtual air data without air-data probes.

Implements the Virtual Air Data (VAD) architecture: inertial measurements fused with
a weather forecast (the *virtual sensor*) in an extended Kalman filter carrying the
vehicle's translational dynamics, an aerodynamic database, a Gauss-Markov model of the
forecast wind error and a Dryden turbulence model.

Imports are kept lazy: ``import vairdata`` is cheap; the subpackages load on use.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
