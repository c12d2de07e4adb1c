"""gac_runtime: real-time geometric admittance control for contact-rich manipulation."""

__version__ = "0.2.0"
