"""Sensitivity-based FE model updating: residuals, sensitivities, MAC/MSF pairing, the loop.

The public API (``from analysis.updating import update``):

- :class:`MeasuredModes`: one measured set (frequencies, shapes at positions, its weighting);
- :func:`update` with :class:`UpdateOptions`, returning an :class:`UpdateResult` (updated
  parameters and their spread, the updated beam, the history, why it stopped);
- :func:`mac`, :func:`auto_mac`, :func:`msf`, :func:`pair_modes`: correlating test and model;
- :func:`modal_sensitivities`: analytic eigenvalue and shape derivatives;
- :func:`anomaly_support`, :func:`nominal_section_scale`: where a profile departs from nominal,
  and the factor that brings its healthy part back to the nominal section.

Modules: `loop` (the update), `anomalies`, `layout`, `evaluation`, `regularisation`, `stopping`,
`residuals`, `sensitivity`, `correlation`, and `paper` (the paper's numerical experiment of
Sec. 3: its beam and datasets A and B).
"""
from fullfield.analysis.updating.anomalies import anomaly_support, moving_average, nominal_section_scale
from fullfield.analysis.updating.correlation import auto_mac, mac, msf, pair_modes
from fullfield.analysis.updating.loop import UpdateHistory, UpdateOptions, UpdateResult, update
from fullfield.analysis.updating.residuals import MeasuredModes, SetResiduals
from fullfield.analysis.updating.sensitivity import ModalSensitivity, finite_difference_sensitivity, modal_sensitivities

__all__ = ["MeasuredModes", "ModalSensitivity", "SetResiduals", "UpdateHistory", "UpdateOptions", "UpdateResult",
           "anomaly_support", "auto_mac", "finite_difference_sensitivity", "mac", "modal_sensitivities",
           "moving_average", "msf", "nominal_section_scale", "pair_modes", "update"]
