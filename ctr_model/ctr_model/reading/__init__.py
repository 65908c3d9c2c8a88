"""What the disk reads: a rate-independent history on the elastic distal twist (docs/model.md
§12). Plain numpy/scipy, no ROS; it uses the elastic model through ``ctr_model.mechanics``'s
public names only.

The public API (what code outside ``ctr_model.reading`` imports, by these names only):
``ReadingModel``, ``ReadingState``, ``READING_KINDS``, ``SCALINGS``, ``MomentContact``,
``relaxed_state``, ``advance``, ``readings_along``, ``elastic_for_reading``,
``reading_slope``, the fits (``ReadingFit``, ``fit_prandtl_ishlinskii``,
``fit_moment_friction``, ``fit_with_shear_modulus_scale``, ``default_thresholds``,
``DEFAULT_ELEMENTS``), ``serial_inflation`` (the AR(1) factor of every fit's uncertainties)
and ``ReadingHistory``, ``ReadingModels``.

Modules:

* ``model``: ReadingModel, ReadingState and the plays: ``relaxed_state``, ``advance``,
  ``readings_along``;
* ``contact``: the distal contact of moment friction (MomentContact) and its scalings;
* ``inverse``: the reading's slope and its exact inverse (``elastic_for_reading``), for control;
* ``fit``: the fit to recorded readings (NNLS, with the shear-modulus scale);
* ``tracking``: the reading followed command by command at the cost of its turning points
  (ReadingHistory, what the model node runs).
"""
from .contact import SCALINGS, MomentContact
from .fit import (DEFAULT_ELEMENTS, ReadingFit, default_thresholds, fit_moment_friction,
                  fit_prandtl_ishlinskii, fit_with_shear_modulus_scale, serial_inflation)
from .inverse import elastic_for_reading, reading_slope
from .model import READING_KINDS, ReadingModel, ReadingState, advance, readings_along, relaxed_state
from .tracking import FAULT_ENV, ReadingHistory, ReadingModels

__all__ = ['READING_KINDS', 'SCALINGS', 'MomentContact', 'ReadingModel', 'ReadingState',
           'relaxed_state', 'advance', 'readings_along', 'elastic_for_reading', 'reading_slope',
           'ReadingFit', 'default_thresholds', 'fit_prandtl_ishlinskii', 'fit_moment_friction',
           'fit_with_shear_modulus_scale', 'DEFAULT_ELEMENTS', 'serial_inflation', 'ReadingHistory',
           'ReadingModels', 'FAULT_ENV']
