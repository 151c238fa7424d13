"""Sensitivity-based FE model updating: residuals, sensitivities, MAC/MSF pairing, the loop.

The public API (``from analysis.updating import update``):

- :class:`MeasuredModes`: one measured set (frequencies, shapes at positions, its weighting);
- :func:`update` with :class:`UpdateOptions`, returning an :class:`UpdateResult` (updated
  parameters and their spread, the updated beam, the history, why it stopped);
- :func:`mac`, :func:`auto_mac`, :func:`msf`, :func:`pair_modes`: correlating test and model;
- :func:`modal_sensitivities`: analytic eigenvalue and shape derivatives;
- :func:`anomaly_support`, :func:`nominal_section_scale`: where a profile departs from nominal,
  and the factor that brings its healthy part back to the nominal section;
- :func:`linearised_uncertainty`, :func:`resolution_length`: what the estimate is worth (its
  covariance, the noise read off the residuals, and what it is an average of);
- :func:`anomaly_figures`, :func:`relative_stiffness`: whether there is an anomaly, where, and
  the bending compliance it adds, with standard deviations.

Modules: `loop` (the update), `uncertainty`, `severity`, `anomalies`, `layout`, `evaluation`, `regularisation`, `stopping`,
`residuals`, `sensitivity`, `correlation`, and `paper` (the paper's numerical experiment of
Sec. 3: its beam and datasets A and B).
"""
from fullfield.analysis.updating.anomalies import anomaly_support, moving_average, nominal_section_scale
from fullfield.analysis.updating.correlation import auto_mac, mac, msf, pair_modes
from fullfield.analysis.updating.loop import UpdateHistory, UpdateOptions, UpdateResult, update
from fullfield.analysis.updating.residuals import MeasuredModes, SetResiduals
from fullfield.analysis.updating.sensitivity import ModalSensitivity, finite_difference_sensitivity, modal_sensitivities
from fullfield.analysis.updating.severity import AnomalyFigures, anomaly_figures, relative_stiffness
from fullfield.analysis.updating.uncertainty import Linearised, linearised_uncertainty, resolution_length

__all__ = ["AnomalyFigures", "Linearised", "MeasuredModes", "ModalSensitivity", "SetResiduals", "UpdateHistory",
           "UpdateOptions", "UpdateResult", "anomaly_figures", "anomaly_support", "auto_mac",
           "finite_difference_sensitivity", "linearised_uncertainty", "mac", "modal_sensitivities", "moving_average",
           "msf", "nominal_section_scale", "pair_modes", "relative_stiffness", "resolution_length", "update"]
