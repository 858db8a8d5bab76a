"""fourdof_edu: integrated control and diagnosis with 4DOF controllers.

A small library behind the course in ``course/``. Every function takes and
returns python-control systems or numpy arrays. One module per idea:

``lti``           nd2sys, zp2sys, daug: mu-Tools style constructors
``interconnect``  sysic: generalized plants from mu-Tools strings
``weights``       lowpass, highpass, bandpass, makeweight
``norms``         hinfnorm, h2norm, sigma, hamiltonian
``hinf``          hinfsyn, h2syn (Riccati synthesis, thesis 4.3.2)
``mu``            mussv (structured singular value bounds, thesis 4.4.1)
``dscale``        fit_dscale: stable minimum-phase D-scale fits (4.4.2, step 3)
``dk``            dkiter: DK-iteration (thesis 4.4.2)
``fourdof``       FourDOF, c_from_k, k_from_c, closed_loop_maps (thesis ch. 3)
``uncertainty``   lft, input/output multiplicative, additive (thesis 4.2)
``plants``        tyler_morari, the rotary pendulum and its numerator-
                  denominator uncertainty (thesis 5.1, 6.1, 6.3)
``simulate``      Scenario, Fault, Noise, step, ramp, simulate
``diagnosis``     alarm_metrics, thresholds, decision logic, observer residuals
``designs``       every design of the thesis as data: designs.build(name)
``reduce``        balanced truncation: hankel_singular_values, balred, balred_info
``implementation`` reduced and sampled controllers, measurement noise
``robustness``    real-parameter mu, checked by a direct search
``explore``       explore: the headless redesign behind the weight explorer
``widgets``       weight_explorer (ipywidgets over explore)
``tradeoff``      tradeoff maps over two weights
``plotting``      plot_sigma, plot_weights, plot_mu, plot_simulation, ...
``exercises``     checkers for the course's exercises
``mutools``       the mu-Tools names of thesis Appendix A

The layers (which module may import which) are in ``ARCHITECTURE.md`` beside
this file, enforced by ``tests/test_layers.py``.

The command line ``python -m fourdof_edu reproduce NAME --out DIR``
designs, simulates and draws any design of the thesis.
"""

__version__ = "0.1.0"

from .lti import nd2sys, zp2sys, daug
from .interconnect import (sysic, SysicError, SysicSyntaxError, SysicNameError,
                           SysicWidthError, ChannelIndexError, AlgebraicLoopError)
from .weights import lowpass, highpass, bandpass, makeweight
from .norms import (hinfnorm, hinfnorm_info, HinfNormInfo, h2norm, sigma,
                    hamiltonian, ImaginaryAxisPoleWarning)
from .hinf import (hinfsyn, h2syn, HinfResult, H2Result, GammaTrial,
                   AssumptionError, SynthesisError)
from .mu import mussv, MuResult, mu_peak, MuPeak
from .dscale import fit_dscale, fit_dscale_info, DScaleFitResult
from .dk import dkiter, DKResult, DKIteration, scaled_plant
from .fourdof import (FourDOF, standard_problem, c_from_k, k_from_c,
                      closed_loop_maps, is_stabilising)
from .uncertainty import (lft, WellPosednessError, input_multiplicative,
                          output_multiplicative, additive)
from .plants import (tyler_morari, PendulumParameters, pendulum_linear,
                     pendulum_rhs, pendulum_jacobian, pendulum_nonlinear,
                     numerator_denominator, numerator_denominator_blk)
from .simulate import (PiecewiseLinear, step, ramp, constant, Fault, Noise,
                       Scenario, NonlinearPlant, SimResult, simulate,
                       SimulationError, UnstableLoopWarning)
from .diagnosis import (AlarmEpisode, ChannelMetrics, AlarmMetrics,
                        alarm_metrics, threshold_from_fault_free,
                        DecisionResult, decision_logic, observer_gain,
                        observer_residual, residual_response)
from .designs import Design, DesignResult, Evaluation, DesignFileError
from . import designs
from .reduce import (hankel_singular_values, stable_unstable_split, balred,
                     balred_info, ReductionResult, reduction_error)
from .robustness import (real_mu, RealMuResult, direct_search_mu,
                         real_stability_margin, RealMargin,
                         RealMarginMismatch, pole_sweep_margin)
from .implementation import (reduce_controller, sampling_period,
                             sample_controller, implement)
from .explore import explore
from .widgets import weight_explorer
from .tradeoff import tradeoff_map, plot_tradeoff
from . import implementation, robustness, widgets, tradeoff
from . import plotting
from . import exercises
from . import mutools

__all__ = [
    "nd2sys", "zp2sys", "daug",
    "sysic", "SysicError", "SysicSyntaxError", "SysicNameError",
    "SysicWidthError", "ChannelIndexError", "AlgebraicLoopError",
    "lowpass", "highpass", "bandpass", "makeweight",
    "hinfnorm", "hinfnorm_info", "HinfNormInfo", "h2norm", "sigma",
    "hamiltonian", "ImaginaryAxisPoleWarning",
    "hinfsyn", "h2syn", "HinfResult", "H2Result", "GammaTrial",
    "AssumptionError", "SynthesisError",
    "mussv", "MuResult", "mu_peak", "MuPeak",
    "fit_dscale", "fit_dscale_info", "DScaleFitResult", "dkiter", "DKResult",
    "DKIteration", "scaled_plant",
    "FourDOF", "standard_problem", "c_from_k", "k_from_c", "closed_loop_maps",
    "is_stabilising",
    "lft", "WellPosednessError", "input_multiplicative",
    "output_multiplicative", "additive", "numerator_denominator",
    "numerator_denominator_blk",
    "tyler_morari", "PendulumParameters", "pendulum_linear", "pendulum_rhs",
    "pendulum_jacobian", "pendulum_nonlinear",
    "PiecewiseLinear", "step", "ramp", "constant", "Fault", "Noise",
    "Scenario", "NonlinearPlant", "SimResult", "simulate", "SimulationError",
    "UnstableLoopWarning",
    "AlarmEpisode", "ChannelMetrics", "AlarmMetrics", "alarm_metrics",
    "threshold_from_fault_free", "DecisionResult", "decision_logic",
    "observer_gain", "observer_residual", "residual_response",
    "Design", "DesignResult", "Evaluation", "DesignFileError", "designs",
    "hankel_singular_values", "stable_unstable_split", "balred",
    "balred_info", "ReductionResult", "reduction_error",
    "real_mu", "RealMuResult", "direct_search_mu", "real_stability_margin",
    "RealMargin", "RealMarginMismatch", "pole_sweep_margin",
    "reduce_controller", "sampling_period", "sample_controller", "implement",
    "explore", "weight_explorer", "tradeoff_map", "plot_tradeoff",
    "implementation", "robustness", "widgets", "tradeoff",
    "plotting", "exercises", "mutools",
]
