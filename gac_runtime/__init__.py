"""gac_runtime: real-time geometric admittance control for contact-rich manipulation."""

__version__ = "0.1.0"
