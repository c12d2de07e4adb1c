"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.core.laws and gac_runtime.core.limits instead. A re-export that warns."""

import warnings

from gac_runtime.core.laws import (LAWS, AdmittanceLaw, CartesianAdmittance, GeometricAdmittance, LawOutput,  # noqa: F401
                                   discrete_spectral_radius, make_law)
from gac_runtime.core.limits import DlsParams, dls_inverse_apply, scale_to_limits  # noqa: F401

warnings.warn("gac_runtime.admittance is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.core.laws and gac_runtime.core.limits",
              DeprecationWarning, stacklevel=2)
