"""Re-export: the admittance laws moved to ``gac_runtime.core.laws`` (limits: ``gac_runtime.core.limits``)."""

from gac_runtime.core.laws import (LAWS, AdmittanceLaw, CartesianAdmittance, GeometricAdmittance, LawOutput,  # noqa: F401
                                   discrete_spectral_radius, make_law)
from gac_runtime.core.limits import DlsParams, dls_inverse_apply, scale_to_limits  # noqa: F401
